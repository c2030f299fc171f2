"""The route verifier's packed batches against a padded block: one fit step and one query's scoring, side by side.

``RouteVerifier._batch`` packs a batch's sequences into rows ``_PACK_GAP`` zeros apart and zeroes every layer's
output off them; the alternative it replaced pads every sequence to the longest of the batch (a (N, C, L) block).
Both run the same network (the convolutions, the pooled head and the linear term), timed in interleaved rounds
with the shared helper (``_timing.py``): a fit step (forward and backward of a batch of ``--queries`` queries of 10
candidates) and the scoring of one query (10 candidates, no gradient, three networks as shipped). Sequence lengths
are drawn log-normally to match the candidates of the phantom's validation crossing cases (median about 210
samples, 90th percentile about 380, at most 600 as there); the values are noise, since only the cost is timed.

    python benchmarks/bench_verifier.py [--rounds 20] [--queries 32] [--out experiments/benchmarks/verifier.csv]
"""

from __future__ import annotations

import argparse
import platform

import numpy as np
import torch
from _timing import interleaved, write_rows

from angionav.planning.ranking import ROUTE_FEATURES
from angionav.planning.route_evidence import SEQUENCE_CHANNELS
from angionav.planning.verifier import RouteVerifier, _network


def padded_scores(verifier: RouteVerifier, net, seqs, feats) -> torch.Tensor:
    """The padded alternative: every sequence zero-padded to the batch's longest, masked only when pooled."""
    length = max(s.shape[1] for s in seqs)
    x = np.zeros((len(seqs), len(SEQUENCE_CHANNELS), length), np.float32)
    valid = np.zeros((len(seqs), length), bool)
    for i, s in enumerate(seqs):
        x[i, :, : s.shape[1]] = (s - verifier.seq_mean[:, None]) / verifier.seq_std[:, None]
        valid[i, : s.shape[1]] = True
    z = net.conv(torch.from_numpy(x))
    v = torch.from_numpy(valid)[:, None]
    top = z.masked_fill(~v, -1e4).max(2).values
    mean = (z * v).sum(2) / v.sum(2).clamp(min=1)
    f = torch.as_tensor((feats - verifier.feat_mean) / verifier.feat_std, dtype=torch.float32)
    return net.head(torch.cat([top, mean], 1))[:, 0] + net.linear(f)[:, 0]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=20)
    parser.add_argument("--queries", type=int, default=32, help="queries per fit step (as fit_verifier)")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--out", default="experiments/benchmarks/verifier.csv")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    channels, features = len(SEQUENCE_CHANNELS), len(ROUTE_FEATURES)
    nets = [_network(channels, features, 32) for _ in range(3)]
    verifier = RouteVerifier(nets, np.zeros(channels), np.ones(channels), np.zeros(features), np.ones(features))

    def draw(n):
        lengths = np.clip(rng.lognormal(np.log(210), 0.45, size=n), 2, 600).astype(int)
        return [rng.normal(size=(channels, m)).astype(np.float32) for m in lengths], rng.normal(size=(n, features))

    step_seqs, step_feats = draw(10 * args.queries)
    query_seqs, query_feats = draw(10)

    def step_packed():
        nets[0](*verifier._batch(step_seqs, step_feats)).sum().backward()

    def step_padded():
        padded_scores(verifier, nets[0], step_seqs, step_feats).sum().backward()

    def query_packed():
        verifier.score_sequences(query_seqs, query_feats)

    def query_padded():
        with torch.no_grad():
            torch.stack([padded_scores(verifier, n, query_seqs, query_feats) for n in nets]).mean(0)

    fns = {
        "fit_step_packed": step_packed,
        "fit_step_padded": step_padded,
        "query_packed": query_packed,
        "query_padded": query_padded,
    }
    wall, _ = interleaved(fns, args.rounds, alternate=True)
    med = {name: 1e3 * float(np.median(values)) for name, values in wall.items()}
    rows = []
    for what in ("fit_step", "query"):
        packed, padded = med[f"{what}_packed"], med[f"{what}_padded"]
        rows.append(
            dict(
                what=what,
                candidates=len(step_seqs) if what == "fit_step" else len(query_seqs),
                packed_median_ms=round(packed, 3),
                padded_median_ms=round(padded, 3),
                padded_over_packed=round(padded / packed, 3),
                rounds=args.rounds,
                torch_threads=args.threads,
                cpu=platform.machine(),
            )
        )
        print(f"{what:9s} packed {packed:8.2f} ms  padded {padded:8.2f} ms  padded / packed {padded / packed:.2f}")
    print(f"-> {write_rows(rows, args.out)}")


if __name__ == "__main__":
    main()
