"""`pdd study serve` in a real browser: headless Chromium (Debian's), driven over the DevTools
protocol through a pipe (no extra package), goes through one evaluator's whole session:
answers each question, submits, reloads mid-way and continues; then the answers file holds
exactly those answers and the screenshot shows the clip. The static version's page is
answered the same way and its CSV scores to the same ratings. CI sets PDD_REQUIRE_CHROMIUM=1,
so there a missing browser fails the test; elsewhere it is skipped."""
import base64
import io
import json
import os
import shutil
import subprocess
import time

import numpy as np
import pytest
from PIL import Image

from conftest import PDD, make_dataset

CHROMIUM = next((c for c in [os.environ.get("PDD_CHROMIUM", ""), "/usr/bin/chromium", "/usr/bin/chromium-browser", shutil.which("chromium") or ""] if c and os.path.exists(c)), None)
EGO_BLUE = (37, 99, 235)


class Browser:
    """Chromium with --remote-debugging-pipe: DevTools messages, NUL-separated JSON, on fds 3 and 4."""

    def __init__(self, profile):
        to_child_r, self.to_child = os.pipe()
        self.from_child, from_child_w = os.pipe()

        def fds():
            os.dup2(to_child_r, 3)
            os.dup2(from_child_w, 4)

        flags = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking", "--disable-component-update", "--disable-sync", "--window-size=1200,1400"]
        self.proc = subprocess.Popen([CHROMIUM, *flags, f"--user-data-dir={profile}", "--remote-debugging-pipe", "about:blank"], preexec_fn=fds, close_fds=False, stderr=subprocess.DEVNULL, stdout=subprocess.DEVNULL)
        os.close(to_child_r)
        os.close(from_child_w)
        self.buf, self.next_id = b"", 0
        target = self.call("Target.createTarget", url="about:blank")["targetId"]
        self.session = self.call("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]
        self.call("Page.enable", session=True)

    def call(self, method, session=False, **params):
        self.next_id += 1
        msg = {"id": self.next_id, "method": method, "params": params}
        if session:
            msg["sessionId"] = self.session
        os.write(self.to_child, json.dumps(msg).encode() + b"\0")
        while True:
            while b"\0" not in self.buf:
                chunk = os.read(self.from_child, 1 << 20)
                assert chunk, "chromium closed the pipe"
                self.buf += chunk
            line, self.buf = self.buf.split(b"\0", 1)
            reply = json.loads(line)
            if reply.get("id") == self.next_id:
                assert "error" not in reply, reply
                return reply["result"]

    def js(self, expr):
        r = self.call("Runtime.evaluate", session=True, expression=expr, awaitPromise=True, returnByValue=True)
        assert "exceptionDetails" not in r, r
        return r["result"].get("value")

    def wait_for(self, expr, timeout=20):
        end = time.time() + timeout
        while time.time() < end:
            try:
                if self.js(expr):
                    return
            except AssertionError:
                pass
            time.sleep(0.1)
        raise AssertionError(f"timed out waiting for {expr}")

    def goto(self, url):
        self.call("Page.navigate", session=True, url=url)
        self.wait_for("document.readyState === 'complete' && location.href !== 'about:blank'")

    def close(self):
        self.proc.kill()
        self.proc.wait()


def answer_visible_trial(b, ratings, submit_selector):
    """Clicks `ratings[k]` for the k-th visible drive's question; returns {clip: rating}."""
    got = b.js(
        f"""(() => {{
        const form = [...document.querySelectorAll('form')].find(f => f.offsetParent !== null);
        const names = [...new Set([...form.querySelectorAll('input[type=radio]')].map(i => i.name))];
        const out = {{}};
        names.forEach((n, k) => {{
            const v = {json.dumps(ratings)}[k];
            form.querySelector(`input[name="${{n}}"][value="${{v}}"]`).click();
            out[n.split('.')[1]] = v;
        }});
        return {{trial: form.querySelector('input[name=trial]')?.value || form.dataset.trial, answers: out}};
    }})()"""
    )
    b.js(f"[...document.querySelectorAll('{submit_selector}')].find(x => x.offsetParent !== null).click(), true")
    return got


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    if CHROMIUM is None:
        assert os.environ.get("PDD_REQUIRE_CHROMIUM") is None, "PDD_REQUIRE_CHROMIUM is set but no chromium was found"
        pytest.skip("no chromium (install Debian's chromium package to run this test)")
    tmp = tmp_path_factory.mktemp("study")
    _, ds = make_dataset(tmp, drivers=2)
    design = tmp / "design.toml"
    design.write_text('routes = ["R01"]\nevaluators = 1\nsecret = "browser"\n[clip]\nfps = 2\nmax_seconds = 6\nwidth_px = 200\nview_height_px = 160\nstrip_height_px = 60\n')
    study = tmp / "study"
    subprocess.run([PDD, "study", "clips", str(ds), "--out", str(study), "--design", str(design)], check=True, capture_output=True)
    return tmp, study


def serve(study):
    proc = subprocess.Popen([PDD, "study", "serve", str(study), "--port", "0", "--json"], stdout=subprocess.PIPE, text=True)
    return proc, json.loads(proc.stdout.readline())


def test_one_evaluator_answers_every_trial_in_chromium_through_a_reload_and_a_restart(study):
    tmp, study_dir = study
    plan = json.loads((study_dir / "assignment.json").read_text())
    trials = plan["evaluators"][0]["trials"]
    assert len(trials) == 2
    server, info = serve(study_dir)
    b = Browser(tmp / "profile")
    given = []
    try:
        link = info["links"]["E01"]
        b.goto(link)
        b.wait_for("document.body.innerText.includes('Trial 1 of 2')")
        # The clips load and show; the question is on the page.
        b.wait_for("[...document.images].every(i => i.complete && i.naturalWidth > 0)")
        assert "look like the reference driver" in b.js("document.body.innerText")
        shot = Image.open(io.BytesIO(base64.b64decode(b.call("Page.captureScreenshot", session=True, format="png")["data"]))).convert("RGB")
        shot.save(os.environ.get("PDD_STUDY_SCREENSHOT", str(tmp / "study-page.png")))
        assert int((np.asarray(shot) == EGO_BLUE).all(axis=-1).sum()) > 20, "the screenshot shows no ego car of a clip"
        given.append(answer_visible_trial(b, [7, 2], "button[type=submit]"))
        b.wait_for("document.body.innerText.includes('Trial 2 of 2')")
        # Reloaded mid-way: the saved trial stays saved, the next one is shown.
        b.call("Page.reload", session=True)
        time.sleep(0.3)
        b.wait_for("document.readyState === 'complete' && document.body.innerText.includes('Trial 2 of 2')")
        # The server is killed between two answers and started again.
        server.kill()
        server.wait()
        server, info = serve(study_dir)
        b.goto(info["links"]["E01"])
        b.wait_for("document.body.innerText.includes('Trial 2 of 2')")
        given.append(answer_visible_trial(b, [4, 9], "button[type=submit]"))
        b.wait_for("document.getElementById('done') !== null")
    finally:
        b.close()
        server.kill()
        server.wait()
    lines = [json.loads(l) for l in (study_dir / "answers.jsonl").read_text().splitlines()]
    want = sorted((g["trial"], clip, r) for g in given for clip, r in g["answers"].items())
    assert sorted((l["trial"], l["clip"], l["rating"]) for l in lines) == want
    assert {l["evaluator"] for l in lines} == {"E01"} and all(l["criterion"] == "alignment" for l in lines)
    assert [g["trial"] for g in given] == [t["trial"] for t in trials]


def test_the_static_page_collects_the_answers_as_a_csv_that_scores(study):
    tmp, study_dir = study
    subprocess.run([PDD, "study", "serve", str(study_dir), "--static"], check=True, capture_output=True)
    token = json.loads((study_dir / "assignment.json").read_text())["evaluators"][0]["token"]
    b = Browser(tmp / "profile-static")
    try:
        b.goto(f"file://{study_dir}/static/{token}/index.html")
        b.wait_for("document.body.innerText.includes('Trial 1 of 2')")
        first = answer_visible_trial(b, [5, 1], "form.trial button")
        b.wait_for("document.body.innerText.includes('Trial 2 of 2')")
        second = answer_visible_trial(b, [8, 3], "form.trial button")
        b.wait_for("getComputedStyle(document.getElementById('end')).display !== 'none'")
        csv = b.js(
            """new Promise(done => { const orig = URL.createObjectURL; URL.createObjectURL = blob => { blob.text().then(done); return orig(blob); };
               document.getElementById('download').click(); })"""
        )
    finally:
        b.close()
    out = study_dir / "static-answers"
    out.mkdir()
    (out / "answers-E01.csv").write_text(csv)
    r = subprocess.run([PDD, "study", "score", str(study_dir), "--answers", str(out / "answers-E01.csv"), "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    ratings = json.loads(r.stdout)
    assert ratings["ratings"] == 4 and ratings["simulated"] == 0
    key = json.loads((study_dir / "key.json").read_text())
    method = {c["clip"]: c["method"] for c in key["clips"]}
    by_method = {}
    for g in (first, second):
        for clip, v in g["answers"].items():
            by_method.setdefault(method[clip], []).append(v)
    for m in ratings["criteria"][0]["methods"]:
        assert m["mean"] == sum(by_method[m["method"]]) / len(by_method[m["method"]]), m
