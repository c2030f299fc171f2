"""Planning cases from the phantom's 3D truth and from ARCADE's SYNTAX labels.

Phantom: one case per true route (ostium -> distal end of a vessel); labels are vessel ids (nearest projected
centreline); crossings are the phantom's apparent crossings with a radius from the two tubes' widths and
their crossing angle. Seeds for evaluation start at ``TEST_SEED_START``; training graphs use lower seeds.

ARCADE: one case per chain of SYNTAX segments from an ostium segment (1 or 5) to a present segment with no
present child, each segment touching the next; source and target are the chain's skeleton endpoints in the
first and last segment farthest from their neighbour segment; the true route is the skeleton path through
the chain's own mask; crossings are the junction groups ``label_arcade`` types as crossings.
"""
from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from scipy.ndimage import binary_closing, binary_dilation, distance_transform_edt

from angionav.planning.cases import Case, CaseInputs
from angionav.planning.metrics import CaseCrossing, path_labels
from angionav.planning.phantom_truth import mask_digest, phantom_arrays, phantom_label_map  # noqa: F401

TEST_SEED_START = 100000
"""Phantom seeds >= this are evaluation images; graph training uses seeds below it."""
ROUTE_SIMPLIFY_PX = {"phantom": 0.25, "arcade": 0.5}
"""True routes are stored as polylines simplified (Douglas-Peucker) to within this many pixels: the phantom's
sub-pixel centrelines tightly, ARCADE's skeleton staircases by half a pixel."""


def simplify(polyline_rc: np.ndarray, tolerance_px: float) -> np.ndarray:
    """(K, 2) polyline with collinear runs merged, within ``tolerance_px`` of the original, rounded to 0.01 px."""
    from skimage.measure import approximate_polygon

    return np.round(approximate_polygon(np.asarray(polyline_rc, dtype=np.float64), tolerance_px), 2)


def lineage_pairs(parent: dict[int, tuple[int, ...]]) -> list[tuple[int, int]]:
    """(ancestor, descendant) pairs of a tree given as node -> parents: a route may pass from a vessel into
    any of its descendants (intermediate segments can be shorter than a crossing's extent)."""
    def ancestors(v, seen=()):
        out = set()
        for p in parent.get(v, ()):
            if p not in seen:
                out |= {p} | ancestors(p, seen + (v,))
        return out

    return sorted({(a, v) for v in parent for a in ancestors(v)})


def phantom_inputs(seed: int, config: dict | None = None, expected_digest: str | None = None) -> CaseInputs:
    """Image, mask, label map and spacing of phantom ``seed`` (``phantom_truth.phantom_arrays``)."""
    return CaseInputs(*phantom_arrays(seed, config, expected_digest))


def crossing_radius_px(sample, crossing) -> float:
    """Extent (px) of an apparent crossing: half the summed tube widths over sin(angle), plus 4 px, in [6, 40]."""
    va, vb = sample.vessels[crossing.a], sample.vessels[crossing.b]
    width = 2 * (va.radius_px[max(crossing.index_a, 0)] + vb.radius_px[max(crossing.index_b, 0)])
    angle = np.deg2rad(crossing.angle_deg) if np.isfinite(crossing.angle_deg) else np.pi / 2
    return float(np.clip(4.0 + 0.5 * width / max(np.sin(angle), 0.1), 6.0, 40.0))


def phantom_cases(seeds: Iterable[int], config: dict | None = None, min_cases: int | None = None,
                  only_crossing: bool = True) -> list[Case]:
    """Cases from phantom seeds: every true route (or only those passing an apparent crossing).

    Stops after the seed at which ``min_cases`` is reached, when given.
    """
    from angionav.data.phantom.generate import generate_phantom

    cases: list[Case] = []
    for seed in seeds:
        s = generate_phantom(int(seed), config)
        related = lineage_pairs({v.id: (() if v.parent is None else (v.parent,)) for v in s.vessels})
        radii = [crossing_radius_px(s, c) for c in s.crossings]
        for r, route in enumerate(s.routes):
            if only_crossing and not route.crossings:
                continue
            crossings = [CaseCrossing(rc=(float(c.rc[0]), float(c.rc[1])), radius_px=radii[i], vessels=(c.a, c.b),
                                      on_route=i in route.crossings) for i, c in enumerate(s.crossings)]
            cases.append(Case(
                id=f"phantom-{seed}-{r}", image=f"phantom:{seed}", source_rc=tuple(map(float, route.path_rc[0])),
                target_rc=tuple(map(float, route.path_rc[-1])), true_route_rc=simplify(route.path_rc, ROUTE_SIMPLIFY_PX["phantom"]),
                crossings=crossings, route_labels=list(route.vessels), related=related,
                spacing=tuple(s.spacing), dataset="phantom",
                meta={"mask_sha1": mask_digest(s.mask), **({"phantom_config": config} if config else {})}))
        if min_cases is not None and len(cases) >= min_cases:
            break
    return cases


def _syntax_tables():
    from angionav.data.arcade import SYNTAX_NAMES, SYNTAX_PARENT

    index = {n: i for i, n in enumerate(SYNTAX_NAMES)}
    related = lineage_pairs({index[c]: tuple(index[p] for p in ps) for c, ps in SYNTAX_PARENT.items()})
    return SYNTAX_NAMES, SYNTAX_PARENT, index, related


def _chains(segment_map: np.ndarray) -> list[list[int]]:
    """Root-to-leaf chains of present, touching SYNTAX segments (class indices)."""
    names, parents, index, _ = _syntax_tables()
    present = {int(v) for v in np.unique(segment_map) if 0 <= v < len(names)}
    grown = {s: binary_dilation(segment_map == s, iterations=3) for s in present}

    def parent_of(s: int) -> int | None:
        for p in parents[names[s]]:
            q = index[p]
            if q in present and (grown[q] & (segment_map == s)).any():
                return q
        return None

    has_child = {parent_of(s) for s in present}
    chains = []
    for leaf in sorted(present - has_child):
        chain = [leaf]
        while parent_of(chain[-1]) is not None and len(chain) <= len(names):
            chain.append(parent_of(chain[-1]))
        if names[chain[-1]] in ("1", "5") and len(chain) >= 2:
            chains.append(chain[::-1])
    return chains


def _far_endpoint(graph, region: np.ndarray, away_from: np.ndarray) -> tuple[int, int] | None:
    """The endpoint node pixel inside ``region`` farthest from the ``away_from`` mask."""
    from angionav.graph.types import ENDPOINT

    dist = distance_transform_edt(~away_from)
    best, best_d = None, -1.0
    for rc in graph.node_rc[graph.node_kind == ENDPOINT]:
        r, c = int(rc[0]), int(rc[1])
        if region[r, c] and dist[r, c] > best_d:
            best, best_d = (r, c), float(dist[r, c])
    return best


def arcade_crossings(graph, segment_map: np.ndarray) -> list[tuple[tuple[float, float], float, tuple[int, int]]]:
    """(rc, radius_px, (segment_a, segment_b)) of the junction groups ``label_arcade`` types as crossings."""
    from angionav.graph.labels import CROSSING_TYPE, label_arcade

    names, parents, _, _ = _syntax_tables()
    lab = label_arcade(graph, segment_map, names, parents)
    out = []
    for grp in graph.groups:
        if lab.node_type[grp.nodes[0]] != CROSSING_TYPE:
            continue
        segs = [int(s) for s in lab.edge_vessel[grp.external_edges] if s >= 0]
        through = sorted({s for s in segs if segs.count(s) >= 2})
        pair = next(((a, b) for a in through for b in through
                     if a < b and names[a] not in parents[names[b]] and names[b] not in parents[names[a]]), None)
        if pair is None:
            continue
        pix = np.concatenate([graph.node_rc[grp.nodes]] + [graph.edge_paths[e] for e in grp.internal_edges])
        rc = pix.mean(0)
        radius = float(max(8.0, np.linalg.norm(pix - rc, axis=1).max() + 6.0))
        out.append(((float(rc[0]), float(rc[1])), radius, pair))
    return out


def arcade_cases(root, split: str = "val", names: list[str] | None = None, **graph_kwargs) -> list[Case]:
    """Cases from ARCADE SYNTAX labels (see the module docstring); ``graph_kwargs`` go to build_vessel_graph."""
    from angionav.data.arcade import list_arcade_names, load_arcade_sample
    from angionav.graph import build_vessel_graph
    from angionav.planning.errors import PlanningError
    from angionav.planning.planners import plan_route

    syntax_names, _, _, related = _syntax_tables()
    cases = []
    for name in names or list_arcade_names(root, split):
        s = load_arcade_sample(root, split, name)
        seg = s.segment_map.astype(np.int64)
        crossings = arcade_crossings(build_vessel_graph(s.mask, **graph_kwargs), seg)
        for chain in _chains(seg):
            own = np.isin(seg, chain)
            chain_mask = own | (s.mask & binary_closing(own, iterations=4))
            g = build_vessel_graph(chain_mask, **graph_kwargs)
            src = _far_endpoint(g, seg == chain[0], seg == chain[1])
            tgt = _far_endpoint(g, seg == chain[-1], seg == chain[-2])
            if src is None or tgt is None:
                continue
            try:
                true = plan_route(g, src, tgt, planner="dijkstra", snap_tolerance_px=2.0).pixel_path
            except PlanningError:
                continue
            if not set(chain) <= set(path_labels(true, seg).tolist()):
                continue
            case_crossings = []
            for rc, radius, pair in crossings:
                near = np.linalg.norm(true - np.asarray(rc), axis=1).min() <= radius
                case_crossings.append(CaseCrossing(rc=rc, radius_px=radius, vessels=pair,
                                                   on_route=bool(near and (pair[0] in chain or pair[1] in chain))))
            cases.append(Case(
                id=f"arcade-{split}-{name}-{syntax_names[chain[-1]]}", image=f"arcade:{split}/{name}",
                source_rc=tuple(map(float, src)), target_rc=tuple(map(float, tgt)), true_route_rc=simplify(true, ROUTE_SIMPLIFY_PX["arcade"]),
                crossings=case_crossings, route_labels=chain, related=related, dataset="arcade",
                meta={"chain": [syntax_names[c] for c in chain]}))
    return cases


def main(argv: list[str] | None = None) -> None:
    """``python -m angionav.planning.case_generation phantom|arcade OUT.jsonl [...]``: write a case file."""
    import argparse

    from angionav.planning.cases import write_cases

    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument("source", choices=("phantom", "arcade"))
    parser.add_argument("out")
    parser.add_argument("--min-cases", type=int, default=300, help="phantom: apparent-crossing cases to reach")
    parser.add_argument("--first-seed", type=int, default=TEST_SEED_START)
    parser.add_argument("--arcade-root", default="../shared/data/arcade")
    parser.add_argument("--split", default="val")
    args = parser.parse_args(argv)
    if args.source == "phantom":
        cases = phantom_cases(range(args.first_seed, args.first_seed + 100 * args.min_cases), min_cases=args.min_cases)
    else:
        cases = arcade_cases(args.arcade_root, args.split)
    path = write_cases(args.out, cases)
    print(f"{len(cases)} cases ({sum(c.is_crossing_case for c in cases)} apparent-crossing) -> {path}")


if __name__ == "__main__":
    main()
