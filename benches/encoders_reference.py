"""The encoders' training step in PyTorch: the reference that `cargo bench --bench encoders`
times pdd against, in the same run and on the same machine.

The model and the step follow `src/encoders` (model.rs, transformer.rs, pooling.rs, loss.rs,
optim.rs) at the shapes of the bench's dataset, which the bench passes as a JSON file:
the scratch pre-LayerNorm Transformer profile encoder over every training driver's profile
(token ids padded to the longest profile, an additive key mask on the padding), masked
adaptive average pooling into L segments, the two-layer GELU projection heads, the route
processor over a batch of windows, cosine logits over a learned temperature, cross-entropy,
global gradient-norm clipping and AdamW. Token ids and window features are random (the
step's cost does not depend on their values); the profile lengths are the dataset's.

Usage: python benches/encoders_reference.py SHAPES.json
Prints one JSON object: the median step time and the medians of its parts, in ms.
Exits with status 3 and a message when PyTorch is not installed (it is optional).
"""

import json
import statistics
import sys
import time


def main():
    try:
        import torch
        import torch.nn.functional as F
    except ImportError:
        print("PyTorch is not installed: the reference step is skipped (pip install torch)", file=sys.stderr)
        sys.exit(3)

    s = json.load(open(sys.argv[1]))
    torch.set_num_threads(s["threads"])
    torch.manual_seed(7)
    gen = torch.Generator().manual_seed(7)

    class Block(torch.nn.Module):
        def __init__(self, d, heads, ff):
            super().__init__()
            self.ln1, self.ln2 = torch.nn.LayerNorm(d, eps=1e-5), torch.nn.LayerNorm(d, eps=1e-5)
            self.qkv, self.out = torch.nn.Linear(d, 3 * d), torch.nn.Linear(d, d)
            self.ff1, self.ff2 = torch.nn.Linear(d, ff), torch.nn.Linear(ff, d)
            self.heads = heads

        def attention(self, x, bias):
            b, t, d = x.shape
            hd = d // self.heads
            q, k, v = self.qkv(x).reshape(b, t, 3, self.heads, hd).permute(2, 0, 3, 1, 4)
            scores = q @ k.transpose(-1, -2) / hd**0.5
            if bias is not None:
                scores = scores + bias
            y = torch.softmax(scores, dim=-1) @ v
            return self.out(y.permute(0, 2, 1, 3).reshape(b, t, d))

        def forward(self, h, bias):
            h = h + self.attention(self.ln1(h), bias)
            return h + self.ff2(F.gelu(self.ff1(self.ln2(h))))

    class Encoder(torch.nn.Module):
        def __init__(self, d, layers, heads, ff):
            super().__init__()
            self.blocks = torch.nn.ModuleList([Block(d, heads, ff) for _ in range(layers)])
            self.ln_final = torch.nn.LayerNorm(d, eps=1e-5)

        def forward(self, h, bias=None):
            for b in self.blocks:
                h = b(h, bias)
            return self.ln_final(h)

    class Head(torch.nn.Module):
        def __init__(self, d_in, d_out):
            super().__init__()
            self.l1, self.l2 = torch.nn.Linear(d_in, d_out), torch.nn.Linear(d_out, d_out)

        def forward(self, x):
            return self.l2(F.gelu(self.l1(x)))

    def segment(i, n, l):
        start = (i * n) // l
        end = -((-(i + 1) * n) // l)
        return start, min(max(end, start + 1), max(n, 1))

    def aap_matrix(lengths, t, l):
        m = torch.zeros(len(lengths), l, t)
        for b, n in enumerate(lengths):
            n = min(max(n, 1), t)
            for i in range(l):
                a, e = segment(i, n, l)
                m[b, i, a:e] = 1.0 / (e - a)
        return m

    tx, rt, L, E = s["text"], s["route"], s["segments"], s["embedding_dim"]
    lengths, t = s["lengths"], s["t"]
    tokens = torch.nn.Parameter(torch.randn(s["vocab"], tx["d_model"]) * 0.02)
    positions = torch.nn.Parameter(torch.randn(tx["max_tokens"], tx["d_model"]) * 0.02)
    text_enc = Encoder(tx["d_model"], tx["layers"], tx["heads"], tx["ff"])
    text_head = Head(L * tx["d_model"], E)
    route_in = torch.nn.Linear(s["features"], rt["d_model"])
    route_pos = torch.nn.Parameter(torch.randn(rt["window"], rt["d_model"]) * 0.02)
    route_enc = Encoder(rt["d_model"], rt["layers"], rt["heads"], rt["ff"])
    route_head = Head(L * rt["d_model"], E)
    log_tau = torch.nn.Parameter(torch.tensor([s["temperature"]]).log())
    params = [tokens, positions, route_pos, log_tau]
    for m in (text_enc, text_head, route_in, route_enc, route_head):
        params += list(m.parameters())
    tr = s["train"]
    opt = torch.optim.AdamW(params, lr=tr["lr"], betas=(tr["beta1"], tr["beta2"]), eps=tr["eps"], weight_decay=tr["weight_decay"])

    n = len(lengths)
    ids = torch.zeros(n, t, dtype=torch.long)
    bias = torch.zeros(n, 1, 1, t)
    for b, ln in enumerate(lengths):
        ids[b, :ln] = torch.randint(5, s["vocab"], (ln,), generator=gen)
        bias[b, ..., ln:] = -1e9
    text_aap = aap_matrix(lengths, t, L)
    route_aap = aap_matrix([rt["window"]] * s["batch"], rt["window"], L)

    def profiles():
        x = tokens[ids] + positions[:t]
        return text_head((text_aap @ text_enc(x, bias)).flatten(1))

    def windows(feats):
        h = route_enc(route_in(feats) + route_pos[: rt["window"]])
        return route_head((route_aap @ h).flatten(1))

    def batch():
        feats = torch.randn(s["batch"], rt["window"], s["features"], generator=gen)
        labels = torch.randint(0, n, (s["batch"],), generator=gen)
        return feats, labels

    def step():
        feats, labels = batch()
        z_p, z_b = profiles(), windows(feats)
        tau = log_tau.clamp(min=torch.log(torch.tensor(0.01)).item(), max=0.0).exp()
        logits = F.normalize(z_b, dim=-1, eps=1e-6) @ F.normalize(z_p, dim=-1, eps=1e-6).T / tau
        loss = F.cross_entropy(logits, labels)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        if tr["grad_clip"] > 0:
            torch.nn.utils.clip_grad_norm_(params, tr["grad_clip"])
        opt.step()

    def timed(f):
        start = time.perf_counter()
        f()
        return (time.perf_counter() - start) * 1e3

    full, text, route = [], [], []
    for i in range(s["steps"] + 3):
        dt = timed(step)
        dt_text = timed(lambda: profiles().square().sum().backward())
        dt_route = timed(lambda: windows(batch()[0]).square().sum().backward())
        if i >= 3:
            full.append(dt)
            text.append(dt_text)
            route.append(dt_route)
    print(json.dumps({
        "torch": torch.__version__,
        "threads": torch.get_num_threads(),
        "step_ms": statistics.median(full),
        "profile_encoder_ms": statistics.median(text),
        "route_processor_ms": statistics.median(route),
    }))


if __name__ == "__main__":
    main()
