"""Route verification: choose among the k cheapest ``gat_transitions`` routes by the image evidence along each.

The route ranker (``planning.ranking``) sees a candidate through a few numbers per junction; on the phantom's
validation crossing cases it adds little to the cheapest candidate (55 % against 53 %), while some candidate of
the first five is correct in 86 %. What tells a wrong candidate is often spread along it: a width that grows where
the route has changed vessel, a kink inside a merged band, an attenuation step where two vessels overlap (the
phantom, like an X-ray, adds the attenuation of overlapping vessels: a crossing is darker than either vessel).
``RouteVerifier`` reads a candidate as the sequence of ``planning.route_evidence`` (the channels of
``SEQUENCE_CHANNELS`` sampled every ``STEP_PX`` pixels along its skeleton path, one of them marking where the
query's other candidates run along it), runs a small dilated 1D convolution over it, pools it, and adds a linear
term over the ranker's ``ROUTE_FEATURES``. A softmax over one query's
candidates (a conditional logit) is fitted (``fit_verifier``) to each candidate's topological path success (the
Table III metric) on phantom seeds no GAT was trained on and no table reports (on the graphs of their ground-truth
masks and, with ``ranking_data --masks``, of predicted masks); an ensemble of such networks (several seeds) averages
their scores.
The planner ``gat_verified`` (``planners.plan_routes``) returns the candidate the verifier scores highest.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from angionav.planning.ranking import ROUTE_FEATURES, route_features
from angionav.planning.route_evidence import SEQUENCE_CHANNELS, candidate_sequences

LAYOUT = "packed-masked"
"""How the networks read a batch: each layer's output is zero off the sequences, so a candidate's score does not
depend on the candidates batched with it (files of the older, padded layout are refused: refit them)."""
_PACK_GAP = 12
"""Zeros between packed sequences: the widest half window of a layer (kernel 7, dilation 4)."""
_PACK_ROW = 2048
"""Samples per row of a packed batch (a few long rows convolve faster than one very long one)."""


def _network(channels: int, features: int, hidden: int):
    import torch
    from torch import nn

    class VerifierNet(nn.Module):
        """Dilated 1D convolutions over route sequences, max- and mean-pooled, plus a linear term on features.

        The sequences of a batch come packed into rows (``RouteVerifier._batch``), ``_PACK_GAP`` zeros apart;
        every layer's output is zeroed off the sequences (``keep``), so each sequence is convolved as if alone,
        zero-padded, and only the gaps, not a padded block per sequence, are computed beside the samples.
        """

        def __init__(self) -> None:
            super().__init__()
            self.conv = nn.Sequential(
                nn.Conv1d(channels, hidden, 7, padding=3),
                nn.ReLU(),
                nn.Conv1d(hidden, hidden, 7, padding=6, dilation=2),
                nn.ReLU(),
                nn.Conv1d(hidden, hidden, 7, padding=12, dilation=4),
                nn.ReLU(),
            )
            self.head = nn.Sequential(nn.Linear(2 * hidden, hidden), nn.ReLU(), nn.Linear(hidden, 1))
            self.linear = nn.Linear(features, 1)

        def forward(
            self, packed: torch.Tensor, keep: torch.Tensor, index: torch.Tensor, lengths: torch.Tensor, feats
        ) -> torch.Tensor:
            h = packed
            for layer in self.conv:
                h = layer(h)
                if isinstance(layer, nn.ReLU):
                    h = h * keep
            z = h.transpose(0, 1).reshape(h.shape[1], -1)[:, index].t()  # (samples, hidden), sequence by sequence
            top = torch.segment_reduce(z, "max", lengths=lengths, axis=0)
            mean = torch.segment_reduce(z, "mean", lengths=lengths, axis=0)
            return self.head(torch.cat([top, mean], 1))[:, 0] + self.linear(feats)[:, 0]

    return VerifierNet()


@dataclass
class RouteVerifier:
    """A fitted verifier: its networks (an ensemble: their scores are averaged), the normalisation of its inputs
    and the candidates it ranks (``k``)."""

    nets: list
    seq_mean: np.ndarray
    seq_std: np.ndarray
    feat_mean: np.ndarray
    feat_std: np.ndarray
    k: int = 10
    hidden: int = 32
    meta: dict = field(default_factory=dict)
    cache_maps: bool = True
    """Compute the evidence maps once per graph and image (``image_evidence``) rather than per query round its
    candidates (the same values; a run-time choice, not saved: per query it is faster after the graph's first)."""
    temperature: float = 1.0
    """Divides the scores before the softmax of a route's ``choice_probability`` (``fit_temperature``; read from
    ``route_verifier_calibration.json`` beside the model by ``Reasoner.from_run``); the choice itself is the same."""

    def _batch(self, seqs: Sequence[np.ndarray], feats: np.ndarray):
        """The networks' inputs: the normalised sequences packed, in order, into rows of at most about ``_PACK_ROW``
        samples (at least the longest sequence's length and two gaps), ``_PACK_GAP`` zeros before, between and after
        them: ``packed`` (R, C, W); ``keep`` (R, 1, W) marks their samples; ``index`` (sum of lengths,) gives the
        sequences' samples, one sequence after the other, in the flattened rows; ``lengths`` (N,) their lengths."""
        import torch

        lengths = [s.shape[1] for s in seqs]
        total = sum(lengths) + _PACK_GAP * (len(lengths) + 1)
        width = max(-(-total // -(-total // _PACK_ROW)), max(lengths) + 2 * _PACK_GAP)  # rows about equally full
        starts, row, at = [], 0, _PACK_GAP
        for n in lengths:
            if at + n + _PACK_GAP > width:
                row, at = row + 1, _PACK_GAP
            starts.append(row * width + at)
            at += n + _PACK_GAP
        x = np.zeros((row + 1, len(SEQUENCE_CHANNELS), width), np.float32)
        keep = np.zeros((row + 1, 1, width), np.float32)
        for s, start, n in zip(seqs, starts, lengths):
            r, c = divmod(start, width)
            x[r, :, c : c + n] = (s - self.seq_mean[:, None]) / self.seq_std[:, None]
            keep[r, 0, c : c + n] = 1.0
        index = np.concatenate([np.arange(start, start + n) for start, n in zip(starts, lengths)])
        f = (np.asarray(feats, np.float64) - self.feat_mean) / self.feat_std
        return (
            torch.from_numpy(x),
            torch.from_numpy(keep),
            torch.from_numpy(index),
            torch.as_tensor(lengths, dtype=torch.int64),
            torch.as_tensor(f, dtype=torch.float32),
        )

    def score_sequences(self, seqs: Sequence[np.ndarray], feats: np.ndarray) -> np.ndarray:
        """Scores of candidates given their sequences and (K, len(ROUTE_FEATURES)) route features."""
        import torch

        if not len(seqs):
            return np.zeros(0)
        if feats.shape != (len(seqs), len(ROUTE_FEATURES)):
            raise ValueError(f"features {feats.shape} do not match {len(seqs)} candidates x {len(ROUTE_FEATURES)}")
        batch = self._batch(seqs, feats)
        with torch.no_grad():
            return torch.stack([net(*batch) for net in self.nets]).mean(0).double().numpy()

    def score(self, routes: Sequence, graph, scores, image: np.ndarray, source_rc, target_rc) -> np.ndarray:
        """Scores of candidate routes (cheapest first) planned with ``scores`` on ``graph`` of ``image``."""
        feats = route_features(routes, graph, scores, scores.transition_geometry)
        seqs = candidate_sequences(routes, graph, image, source_rc, target_rc, cache=self.cache_maps)
        return self.score_sequences(seqs, feats)

    def choose(self, routes: Sequence, graph, scores, image: np.ndarray, source_rc, target_rc) -> int:
        """Index of the chosen candidate (0 when there is none)."""
        s = self.score(routes, graph, scores, image, source_rc, target_rc)
        return int(np.argmax(s)) if len(s) else 0

    def save(self, path: str | Path) -> None:
        import torch

        torch.save(
            dict(
                state_dicts=[{k: v.detach().cpu() for k, v in net.state_dict().items()} for net in self.nets],
                seq_mean=self.seq_mean.tolist(),
                seq_std=self.seq_std.tolist(),
                feat_mean=self.feat_mean.tolist(),
                feat_std=self.feat_std.tolist(),
                k=int(self.k),
                hidden=int(self.hidden),
                channels=list(SEQUENCE_CHANNELS),
                features=list(ROUTE_FEATURES),
                layout=LAYOUT,
                meta=dict(self.meta),
            ),
            path,
        )

    @classmethod
    def load(cls, path: str | Path) -> RouteVerifier:
        """Read a saved verifier (tensors and plain values only: ``torch.load(weights_only=True)``).

        Raises:
            ValueError: the file was fitted to other sequence channels or route features than this version's, or by
                a version whose networks read batches otherwise (``LAYOUT``).
        """
        import torch

        doc = torch.load(path, map_location="cpu", weights_only=True)
        if tuple(doc["channels"]) != SEQUENCE_CHANNELS or tuple(doc["features"]) != ROUTE_FEATURES:
            raise ValueError(f"{path}: the verifier's inputs are not this version's SEQUENCE_CHANNELS / ROUTE_FEATURES")
        if doc.get("layout") != LAYOUT:
            raise ValueError(
                f"{path}: fitted by an older verifier (batch layout {doc.get('layout', 'padded')}): refit it"
            )
        nets = []
        for state in doc["state_dicts"]:
            nets.append(_network(len(SEQUENCE_CHANNELS), len(ROUTE_FEATURES), int(doc["hidden"])))
            nets[-1].load_state_dict({k: v.float() for k, v in state.items()})
            nets[-1].eval()
        arr = {key: np.asarray(doc[key], np.float64) for key in ("seq_mean", "seq_std", "feat_mean", "feat_std")}
        return cls(nets, k=int(doc["k"]), hidden=int(doc["hidden"]), meta=dict(doc.get("meta", {})), **arr)


def choice_probabilities(scores: np.ndarray, temperature: float = 1.0) -> np.ndarray:
    """Softmax of one query's candidate scores divided by ``temperature`` (the conditional logit's probabilities)."""
    z = np.asarray(scores, dtype=np.float64) / float(temperature)
    if not len(z):
        return z
    e = np.exp(z - z.max())
    return e / e.sum()


def fit_temperature(scores: Sequence[np.ndarray], correct: Sequence[bool], bounds=(0.05, 200.0)) -> float:
    """The temperature T that makes ``choice_probabilities(s, T)`` of each query's chosen (highest-scoring)
    candidate the probability that it is correct: the minimum over T of the binary log loss of ``correct`` (whether
    each query's chosen candidate is right; a query with no correct candidate counts as wrong) under those
    probabilities. Temperature scaling: the choices stay the same; fit it on cases the chooser was not fitted on."""
    from scipy.optimize import minimize_scalar

    y = np.asarray(correct, dtype=bool)
    if len(y) != len(scores) or not len(y):
        raise ValueError(f"{len(scores)} queries' scores but {len(y)} outcomes")

    def loss(log_t: float) -> float:
        p = np.array([choice_probabilities(s, np.exp(log_t)).max() for s in scores])
        p = np.clip(p, 1e-9, 1 - 1e-9)
        return float(-np.mean(np.where(y, np.log(p), np.log1p(-p))))

    lo, hi = np.log(bounds[0]), np.log(bounds[1])
    return float(np.exp(minimize_scalar(loss, bounds=(lo, hi), method="bounded", options={"xatol": 1e-4}).x))


def _query_loss(s, query, ok, n_queries: int):
    """Mean over queries of -log(sum of the softmax over the query's candidates of its correct ones)."""
    import torch

    top = torch.full((n_queries,), -1e9).scatter_reduce(0, query, s.detach(), "amax")
    e = torch.exp(s - top[query])
    den = torch.zeros(n_queries).index_add(0, query, e)
    num = torch.zeros(n_queries).index_add(0, query, e * ok.float())
    return -(torch.log(num + 1e-12) - torch.log(den)).mean()


def fit_verifier(
    sequences: Sequence[Sequence[np.ndarray]],
    feats: Sequence[np.ndarray],
    labels: Sequence[Sequence[bool]],
    k: int = 10,
    epochs: int = 30,
    batch_queries: int = 32,
    lr: float = 3e-3,
    weight_decay: float = 1e-3,
    hidden: int = 32,
    seed: int = 0,
    ensemble: int = 1,
) -> RouteVerifier:
    """Fit a RouteVerifier on queries (per query: candidate sequences, (K, F) route features, K outcomes).

    Only a query's first ``k`` candidates count; queries whose candidates are all correct or all wrong carry no
    information and are skipped. AdamW with a one-cycle learning rate, ``epochs`` passes over the queries.
    ``ensemble``: how many networks to fit (seeds ``seed``, ``seed + 1``, ...; one normalisation), whose scores
    the verifier averages.
    """
    use = [
        i
        for i, y in enumerate(labels)
        if len(y[:k]) > 1 and any(y[:k]) and not all(y[:k]) and len(sequences[i]) >= len(y[:k])
    ]
    if not use:
        raise ValueError("no query has both a correct and a wrong candidate: nothing to fit")
    if ensemble < 1:
        raise ValueError(f"ensemble must be at least 1, got {ensemble}")
    all_f = np.concatenate([np.asarray(feats[i][:k], np.float64) for i in use])
    all_s = np.concatenate([s for i in use for s in sequences[i][:k]], axis=1).astype(np.float64)
    verifier = RouteVerifier(
        [],
        all_s.mean(1),
        all_s.std(1) + 1e-6,
        all_f.mean(0),
        all_f.std(0) + 1e-6,
        k=k,
        hidden=hidden,
        meta=dict(queries=len(use), epochs=epochs, seed=seed, ensemble=ensemble),
    )
    for member in range(ensemble):
        verifier.nets.append(
            _fit_network(
                verifier, sequences, feats, labels, use, epochs, batch_queries, lr, weight_decay, seed + member
            )
        )
    return verifier


def _fit_network(verifier, sequences, feats, labels, use, epochs, batch_queries, lr, weight_decay, seed):
    """One network of ``fit_verifier``, fitted on the queries ``use`` with ``verifier``'s normalisation."""
    import torch

    k = verifier.k
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    net = _network(len(verifier.seq_mean), len(verifier.feat_mean), verifier.hidden)
    opt = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=weight_decay)
    per_epoch = (len(use) + batch_queries - 1) // batch_queries
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, lr, total_steps=epochs * per_epoch)
    net.train()
    order = np.array(use)
    for _ in range(epochs):
        rng.shuffle(order)
        for b in range(0, len(order), batch_queries):
            idx = order[b : b + batch_queries]
            seqs = [s for i in idx for s in sequences[i][:k]]
            f = np.concatenate([np.asarray(feats[i][:k]) for i in idx])
            query = torch.as_tensor(np.repeat(np.arange(len(idx)), [len(labels[i][:k]) for i in idx]))
            ok = torch.as_tensor(np.concatenate([np.asarray(labels[i][:k], bool) for i in idx]))
            loss = _query_loss(net(*verifier._batch(seqs, f)), query, ok, len(idx))
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
    net.eval()
    return net


__all__ = [
    "RouteVerifier",
    "choice_probabilities",
    "fit_temperature",
    "fit_verifier",
]
