//! The pages evaluators see: one trial (its reference clips, the rated clips, each with its
//! instruction where the design gives one, and the 0–10 questions), for the server (one
//! trial per page, a form posted back) and for the static version (every trial in one page,
//! shown one at a time, the answers kept in the browser and downloaded as CSV). Nothing on a
//! page names a method, a driver or a route: clips are called A, B, C in the order the
//! assignment shows them.

use super::design::{EvaluatorPlan, ShownClip, ShownTrial};
use super::params::{Criterion, RATING_MAX};
use crate::stats::plots::esc;
use std::fmt::Write as _;

const CSS: &str = "body{font-family:system-ui,sans-serif;max-width:1100px;margin:1em auto;padding:0 1em;color:#111}\
.clips{display:flex;flex-wrap:wrap;gap:1em}.clip{border:1px solid #ccc;border-radius:6px;padding:.5em}\
.clip img{display:block}.ref{background:#f4f7ff}.q{margin:.4em 0}.q label{margin-right:.35em;white-space:nowrap}\
.note{color:#555;font-size:.9em}button{font-size:1.05em;padding:.4em 1.2em}";

/// The name a page gives the k-th clip: A, B, ..., Z, AA, ...
pub fn letter(k: usize) -> String {
    let mut k = k;
    let mut s = String::new();
    loop {
        s.insert(0, (b'A' + (k % 26) as u8) as char);
        if k < 26 {
            return s;
        }
        k = k / 26 - 1;
    }
}

/// The input name of one rating: `r.<clip>.<criterion>`.
pub fn field(clip: &str, c: Criterion) -> String {
    format!("r.{clip}.{}", c.as_str())
}

fn figure(out: &mut String, c: &ShownClip, title: &str, src: &str, class: &str) {
    let speed = if c.speedup > 1 { format!(" (plays {}× faster than real time)", c.speedup) } else { String::new() };
    let _ = write!(out, "<div class=\"clip {class}\"><b>{}</b><span class=\"note\">{}</span>", esc(title), esc(&speed));
    if let Some(i) = &c.instruction {
        let _ = write!(out, "<div>Instruction: drive <b>{}</b></div>", esc(i));
    }
    let _ = write!(out, "<img src=\"{}\" alt=\"{}\">", esc(src), esc(title));
}

/// One trial's clips and questions (the inside of a form).
pub fn trial_body(t: &ShownTrial, criteria: &[Criterion], src: &dyn Fn(&str) -> String) -> String {
    let mut out = String::new();
    if !t.references.is_empty() {
        out.push_str("<h3>The reference driver</h3><p class=\"note\">These are drives of the driver the clips below are compared with.</p><div class=\"clips\">");
        for (k, c) in t.references.iter().enumerate() {
            figure(&mut out, c, &format!("Reference {}", k + 1), &src(&c.clip), "ref");
            out.push_str("</div>");
        }
        out.push_str("</div>");
    }
    out.push_str("<h3>Rate each drive</h3><p class=\"note\">Seen from above, the drive's car in blue, heading up; other cars grey, people orange; stop lines red, amber or green. Under each view: its speed (blue, top) and acceleration (green, bottom) over the whole drive, the black line at the present.</p><div class=\"clips\">");
    for (k, c) in t.clips.iter().enumerate() {
        figure(&mut out, c, &format!("Drive {}", letter(k)), &src(&c.clip), "");
        for &q in criteria {
            let _ = write!(out, "<div class=\"q\"><div>{}</div>", esc(q.question()));
            for v in 0..=RATING_MAX {
                let _ = write!(out, "<label><input type=\"radio\" name=\"{}\" value=\"{v}\" required> {v}</label>", field(&c.clip, q));
            }
            out.push_str("</div>");
        }
        out.push_str("</div>");
    }
    out.push_str("</div>");
    out
}

fn page(title: &str, body: &str) -> String {
    format!("<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><meta name=\"robots\" content=\"noindex\"><title>{}</title><style>{CSS}</style></head><body>\n{body}</body></html>\n", esc(title))
}

/// The server's page of trial `index` (0-based) of `e`'s `total`.
pub fn trial_page(e: &EvaluatorPlan, index: usize, criteria: &[Criterion], base: &str) -> String {
    let t = &e.trials[index];
    let src = |clip: &str| format!("{base}/clip/{clip}.gif");
    let body = format!(
        "<h1>Driving study</h1><p>Trial {} of {}. Watch each clip (they loop), then rate every drive. Your answers are saved when you press Save.</p>\n<form method=\"post\" action=\"{base}/answer\"><input type=\"hidden\" name=\"trial\" value=\"{}\">{}<p><button type=\"submit\">Save and continue</button></p></form>\n",
        index + 1,
        e.trials.len(),
        esc(&t.trial),
        trial_body(t, criteria, &src)
    );
    page("Driving study", &body)
}

pub fn done_page(e: &EvaluatorPlan) -> String {
    page(
        "Driving study",
        &format!("<h1>Driving study</h1><p id=\"done\">Thank you: all {} trials are saved. You can close this page.</p>\n", e.trials.len()),
    )
}

pub fn message_page(title: &str, text: &str) -> String {
    page(title, &format!("<h1>{}</h1><p>{}</p>\n", esc(title), esc(text)))
}

/// The static version for `e`: every trial in one page, one shown at a time; the answers stay
/// in the browser (localStorage) and the last step downloads them as `answers-<E>.csv`, the
/// file `pdd study score` reads.
pub fn static_page(e: &EvaluatorPlan, criteria: &[Criterion]) -> String {
    let src = |clip: &str| format!("../clips/{clip}.gif");
    let mut body = format!("<h1>Driving study</h1><p>Evaluator {}. Watch each clip (they loop), then rate every drive; at the end, download your answers and send the file back.</p>\n", esc(&e.evaluator));
    for (k, t) in e.trials.iter().enumerate() {
        let _ = write!(
            body,
            "<form class=\"trial\" data-trial=\"{}\" style=\"display:none\"><p>Trial {} of {}.</p>{}<p><button type=\"submit\">Next</button></p></form>\n",
            esc(&t.trial),
            k + 1,
            e.trials.len(),
            trial_body(t, criteria, &src)
        );
    }
    let _ = write!(
        body,
        "<div id=\"end\" style=\"display:none\"><p>All trials are rated.</p><button id=\"download\">Download answers (answers-{0}.csv)</button></div>\n<script>\n\
const EV={ev:?};const KEY='pdd-study-'+EV;const forms=[...document.querySelectorAll('form.trial')];\n\
let saved=JSON.parse(localStorage.getItem(KEY)||'{{}}');\n\
function show(){{const i=forms.findIndex(f=>!saved[f.dataset.trial]);forms.forEach((f,k)=>f.style.display=k===i?'':'none');document.getElementById('end').style.display=i<0?'':'none';}}\n\
forms.forEach(f=>f.addEventListener('submit',ev=>{{ev.preventDefault();const r={{}};new FormData(f).forEach((v,k)=>r[k]=v);saved[f.dataset.trial]=r;localStorage.setItem(KEY,JSON.stringify(saved));show();}}));\n\
document.getElementById('download').addEventListener('click',()=>{{let csv='evaluator,trial,clip,criterion,rating\\n';\
for(const [t,r] of Object.entries(saved)){{for(const [k,v] of Object.entries(r)){{const p=k.split('.');csv+=[EV,t,p[1],p[2],v].join(',')+'\\n';}}}}\
const a=document.createElement('a');a.href=URL.createObjectURL(new Blob([csv],{{type:'text/csv'}}));a.download='answers-'+EV+'.csv';a.click();}});\n\
show();\n</script>\n",
        esc(&e.evaluator),
        ev = e.evaluator
    );
    page("Driving study", &body)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn letters_run_past_z() {
        assert_eq!([0, 1, 25, 26, 27, 51, 52].map(letter), ["A", "B", "Z", "AA", "AB", "AZ", "BA"]);
    }
}
