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
from scipy.spatial import cKDTree

from angionav.data.phantom.config import PHANTOM_SEED_START
from angionav.planning.cases import Case, CaseInputs
from angionav.planning.metrics import CaseCrossing, path_labels
from angionav.planning.phantom_truth import mask_digest, phantom_arrays, phantom_label_map  # noqa: F401

TEST_SEED_START = PHANTOM_SEED_START["test"]
"""Phantom seeds >= this are evaluation images; graph training uses seeds below it."""
CROSSING_TEST_SEED_START = 200000
"""The held-out crossing cases (``experiments/cases/phantom_crossings_test.jsonl``) come from seeds >= this, inside
the evaluation range and apart from the older ``phantom_test.jsonl`` (100000..), so nothing was tuned on them."""
X_MIN_ANGLE_DEG = 25.0
"""A genuine crossing at a smaller angle, or whose overlap is longer than ``SIDE_OVERLAP_FACTOR`` x the summed
radii, is side-by-side (the two lumens merge into one band); otherwise it is X-type."""
SIDE_OVERLAP_FACTOR = 5.0
BIFURCATION_MARGIN_PX = 10.0
"""A crossing is beside a bifurcation when a branch point lies within half its overlap + 2 r + this of its centre."""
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
    """Extent (px) of an apparent crossing: half the summed tube widths over sin(angle), or half its overlap
    length along the vessels (:func:`overlap_length_px`) when longer, plus 4 px, in [6, 150]."""
    va, vb = sample.vessels[crossing.a], sample.vessels[crossing.b]
    width = 2 * (va.radius_px[max(crossing.index_a, 0)] + vb.radius_px[max(crossing.index_b, 0)])
    angle = np.deg2rad(crossing.angle_deg) if np.isfinite(crossing.angle_deg) else np.pi / 2
    half = max(0.5 * width / max(np.sin(angle), 0.1), 0.5 * overlap_length_px(sample, crossing))
    return float(np.clip(4.0 + half, 6.0, 150.0))


def _overlap_run(v, near: np.ndarray, index: int) -> float:
    """Arc length (px) of the run of ``near`` centreline points of ``v`` around ``index``."""
    if not near[index]:
        return 0.0
    lo, hi = index, index
    while lo > 0 and near[lo - 1]:
        lo -= 1
    while hi + 1 < len(near) and near[hi + 1]:
        hi += 1
    return float(np.linalg.norm(np.diff(v.points_rc[lo : hi + 1], axis=0), axis=1).sum())


def overlap_length_px(sample, crossing) -> float:
    """Length (px) over which the two projected tubes of a crossing overlap: the longer of the runs, on either
    vessel, of centreline points closer than r_a + r_b to the other vessel's projected centreline around the
    crossing."""
    va, vb = sample.vessels[crossing.a], sample.vessels[crossing.b]
    out = 0.0
    for v, w, idx in ((va, vb, crossing.index_a), (vb, va, crossing.index_b)):
        if idx < 0:
            continue
        d, j = cKDTree(w.points_rc).query(v.points_rc)
        near = d <= v.radius_px + w.radius_px[j]
        out = max(out, _overlap_run(v, near, int(idx)))
    return out


def vessel_relation(vessels, a: int, b: int) -> str:
    """ "ancestor" (one is an ancestor of the other), "sibling" (same parent) or "unrelated"."""

    def ancestors(v):
        out = []
        while vessels[v].parent is not None:
            v = vessels[v].parent
            out.append(v)
        return out

    if a in ancestors(b) or b in ancestors(a):
        return "ancestor"
    if vessels[a].parent is not None and vessels[a].parent == vessels[b].parent:
        return "sibling"
    return "unrelated"


def crossing_tags(sample) -> list[dict]:
    """Per apparent crossing of a phantom sample: type ("x" or "side"), angle_deg, overlap_px, relation,
    bifurcation_px (distance from the centre to the nearest branch point) and genuine (no branch point within
    half the overlap + 2 r + BIFURCATION_MARGIN_PX: not an overlap of a vessel with its ancestor or sibling at their
    branch point, nor a crossing beside a bifurcation)."""
    bif = np.array([b.rc for b in sample.bifurcations]).reshape(-1, 2)
    tags = []
    for c in sample.crossings:
        va, vb = sample.vessels[c.a], sample.vessels[c.b]
        ra, rb = float(va.radius_px[max(c.index_a, 0)]), float(vb.radius_px[max(c.index_b, 0)])
        overlap = overlap_length_px(sample, c)
        angle = float(c.angle_deg) if np.isfinite(c.angle_deg) else 90.0
        side = angle < X_MIN_ANGLE_DEG or overlap > SIDE_OVERLAP_FACTOR * (ra + rb)
        d_bif = float(np.linalg.norm(bif - np.asarray(c.rc), axis=1).min()) if len(bif) else np.inf
        genuine = d_bif > 0.5 * overlap + 2 * max(ra, rb) + BIFURCATION_MARGIN_PX
        tags.append(
            dict(
                type="side" if side else "x",
                angle_deg=round(angle, 1),
                overlap_px=round(overlap, 1),
                relation=vessel_relation(sample.vessels, c.a, c.b),
                bifurcation_px=round(min(d_bif, 1e4), 1),
                genuine=bool(genuine),
            )
        )
    return tags


AMBIGUOUS_END_PX = 2.0
"""An end of a true route (source or target) closer than this (px) to the lumen of a vessel outside the route's
chain (distance to that vessel's projected centreline minus its projected radius) lies on two vessels in 2D: a
point given there does not say which of the two is meant (a distal end that ends on another vessel, a target
inside a crossing). Such cases are tagged (``meta["ambiguous_end"]``), not dropped; Table III reports them apart."""


def end_clearance_px(sample, point_rc, own: set[int]) -> float:
    """Distance (px) from ``point_rc`` to the nearest lumen edge of a phantom vessel not in ``own`` (negative:
    inside that lumen); inf when every vessel is in ``own``."""
    pt = np.asarray(point_rc, dtype=np.float64)
    best = np.inf
    for v in sample.vessels:
        if v.id in own:
            continue
        d = np.linalg.norm(v.points_rc - pt, axis=1)
        j = int(np.argmin(d))
        best = min(best, float(d[j] - v.radius_px[j]))
    return best


def route_self_overlap(sample, route) -> bool:
    """True when the true route overlaps itself in 2D: two of its centreline points whose tubes overlap
    (closer than r_i + r_j) though they are far apart along the route (more than 4 (r_i + r_j) + 10 px of arc:
    the left main seen end-on, a branch folding back over its parent)."""
    vessels = sample.vessels
    ends = [vessels[n].branch_index for n in route.vessels[1:]] + [len(vessels[route.vessels[-1]].points_rc) - 1]
    pts = np.concatenate(
        [vessels[v].points_rc[(0 if i == 0 else 1) : e + 1] for i, (v, e) in enumerate(zip(route.vessels, ends))]
    )
    rad = np.concatenate(
        [vessels[v].radius_px[(0 if i == 0 else 1) : e + 1] for i, (v, e) in enumerate(zip(route.vessels, ends))]
    )
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    pairs = cKDTree(pts).query_pairs(2 * float(rad.max()), output_type="ndarray")
    if len(pairs) == 0:
        return False
    i, j = pairs[:, 0], pairs[:, 1]
    close = np.linalg.norm(pts[i] - pts[j], axis=1) < rad[i] + rad[j]
    far = np.abs(arc[i] - arc[j]) > 4 * (rad[i] + rad[j]) + 10
    return bool((close & far).any())


def phantom_cases(
    seeds: Iterable[int],
    config: dict | None = None,
    min_cases: int | None = None,
    only_crossing: bool = True,
    genuine_only: bool = False,
) -> list[Case]:
    """Cases from phantom seeds: every true route (or only those passing an apparent crossing).

    Each case's ``meta`` carries ``crossing_tags`` (:func:`crossing_tags`, in the order of ``crossings``),
    ``self_overlap`` (:func:`route_self_overlap`), ``genuine_types``: the types ("x", "side") of the genuine
    crossings on the route that are not crossings of two of the route's own vessels, ``end_clearance_px``
    (:func:`end_clearance_px` of the source and the target) and ``ambiguous_end`` (:data:`AMBIGUOUS_END_PX`). ``genuine_only``: keep
    only routes that do not overlap themselves and pass at least one genuine crossing (the crossing cases).
    Stops after the seed at which ``min_cases`` is reached, when given.
    """
    from angionav.data.phantom.generate import generate_phantom

    cases: list[Case] = []
    for seed in seeds:
        s = generate_phantom(int(seed), config)
        related = lineage_pairs({v.id: (() if v.parent is None else (v.parent,)) for v in s.vessels})
        radii = [crossing_radius_px(s, c) for c in s.crossings]
        tags = crossing_tags(s)
        for r, route in enumerate(s.routes):
            if only_crossing and not route.crossings:
                continue
            own = set(route.vessels)
            genuine = sorted(
                {
                    tags[i]["type"]
                    for i in route.crossings
                    if tags[i]["genuine"] and not {s.crossings[i].a, s.crossings[i].b} <= own
                }
            )
            overlap = route_self_overlap(s, route)
            clearance = [end_clearance_px(s, route.path_rc[k], own) for k in (0, -1)]
            if genuine_only and (overlap or not genuine):
                continue
            crossings = [
                CaseCrossing(
                    rc=(float(c.rc[0]), float(c.rc[1])),
                    radius_px=radii[i],
                    vessels=(c.a, c.b),
                    on_route=i in route.crossings,
                )
                for i, c in enumerate(s.crossings)
            ]
            cases.append(
                Case(
                    id=f"phantom-{seed}-{r}",
                    image=f"phantom:{seed}",
                    source_rc=tuple(map(float, route.path_rc[0])),
                    target_rc=tuple(map(float, route.path_rc[-1])),
                    true_route_rc=simplify(route.path_rc, ROUTE_SIMPLIFY_PX["phantom"]),
                    crossings=crossings,
                    route_labels=list(route.vessels),
                    related=related,
                    spacing=tuple(s.spacing),
                    dataset="phantom",
                    meta={
                        "mask_sha1": mask_digest(s.mask),
                        "crossing_tags": tags,
                        "self_overlap": overlap,
                        "genuine_types": genuine,
                        "end_clearance_px": [round(min(c, 1e4), 2) for c in clearance],
                        "ambiguous_end": bool(min(clearance) < AMBIGUOUS_END_PX),
                        **({"phantom_config": config} if config else {}),
                    },
                )
            )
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
        pair = next(
            (
                (a, b)
                for a in through
                for b in through
                if a < b and names[a] not in parents[names[b]] and names[b] not in parents[names[a]]
            ),
            None,
        )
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
                case_crossings.append(
                    CaseCrossing(
                        rc=rc,
                        radius_px=radius,
                        vessels=pair,
                        on_route=bool(near and (pair[0] in chain or pair[1] in chain)),
                    )
                )
            cases.append(
                Case(
                    id=f"arcade-{split}-{name}-{syntax_names[chain[-1]]}",
                    image=f"arcade:{split}/{name}",
                    source_rc=tuple(map(float, src)),
                    target_rc=tuple(map(float, tgt)),
                    true_route_rc=simplify(true, ROUTE_SIMPLIFY_PX["arcade"]),
                    crossings=case_crossings,
                    route_labels=chain,
                    related=related,
                    dataset="arcade",
                    meta={"chain": [syntax_names[c] for c in chain]},
                )
            )
    return cases


ARCADE_MIN_OVERLAP_PX = 10
"""Two SYNTAX polygons that share fewer pixels than this only touch at their outlines."""


def arcade_polygon_crossings(
    label_path, shape: tuple[int, int], min_overlap_px: int = ARCADE_MIN_OVERLAP_PX
) -> list[dict]:
    """Apparent crossings mined from one image's SYNTAX polygons: every connected overlap (>= ``min_overlap_px``
    pixels) of two segment polygons that are neither ancestor and descendant in the SYNTAX tree (parent and child
    segments overlap where they join) nor siblings (same parent: they overlap at their shared branch point).
    Returns dicts rc (overlap centroid, (row, col)), area_px, segments (class indices, a < b)."""
    import cv2

    from angionav.data.arcade import SYNTAX_NAMES

    names, parents, index, related = _syntax_tables()
    related = {frozenset(p) for p in related}
    h, w = shape
    layers: list[tuple[int, np.ndarray]] = []
    for line in open(label_path).read().splitlines():
        values = line.split()
        if len(values) < 7 or int(values[0]) >= len(SYNTAX_NAMES):
            continue
        xy = np.asarray(values[1:], dtype=np.float64).reshape(-1, 2) * (w, h)
        layer = np.zeros(shape, np.uint8)
        cv2.fillPoly(layer, [np.round(xy * 16).astype(np.int32)], 1, lineType=cv2.LINE_8, shift=4)
        layers.append((int(values[0]), layer > 0))
    out = []
    for i, (a, la) in enumerate(layers):
        for b, lb in layers[i + 1 :]:
            if a == b or frozenset((a, b)) in related:
                continue
            if set(parents[names[a]]) & set(parents[names[b]]):
                continue  # siblings
            both = la & lb
            if both.sum() < min_overlap_px:
                continue
            count, lab = cv2.connectedComponents(both.astype(np.uint8), connectivity=8)
            for k in range(1, count):
                rr, cc = np.nonzero(lab == k)
                if len(rr) >= min_overlap_px:
                    out.append(
                        dict(
                            rc=(float(rr.mean()), float(cc.mean())),
                            area_px=int(len(rr)),
                            segments=(min(a, b), max(a, b)),
                        )
                    )
    return out


def arcade_crossing_counts(root, cases: list[Case], split: str = "val", reach_px: float = 3.0) -> dict:
    """How many ARCADE ``cases`` pass a polygon crossing (:func:`arcade_polygon_crossings`, 512 x 512 images): the
    chain holds one of its two segments and the true route comes within the overlap's equivalent radius
    (sqrt(area / pi)) + ``reach_px`` of its centroid. Returns dict(images, crossings, cases, cases_passing)."""
    from angionav.data.arcade import split_dir
    from angionav.planning.metrics import densify

    by_image: dict[str, list[dict]] = {}
    base = split_dir(root, split)
    for case in cases:
        name = case.image.split("/", 1)[1]
        if name not in by_image:
            by_image[name] = arcade_polygon_crossings(base / "labels" / f"{name}.txt", (512, 512))
    passing = 0
    for case in cases:
        found = by_image[case.image.split("/", 1)[1]]
        route = densify(case.true_route_rc, 0.5)
        for c in found:
            radius = np.sqrt(c["area_px"] / np.pi) + reach_px
            if (
                set(c["segments"]) & set(case.route_labels)
                and np.linalg.norm(route - np.asarray(c["rc"]), axis=1).min() <= radius
            ):
                passing += 1
                break
    return dict(
        images=len(by_image), crossings=sum(len(v) for v in by_image.values()), cases=len(cases), cases_passing=passing
    )


def main(argv: list[str] | None = None) -> None:
    """``python -m angionav.planning.case_generation phantom|arcade OUT.jsonl [...]``: write a case file."""
    import argparse

    from angionav.planning.cases import write_cases

    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument(
        "source",
        choices=("phantom", "arcade", "arcade-crossings"),
        help="arcade-crossings: count the cases of the case file OUT that pass a SYNTAX polygon crossing",
    )
    parser.add_argument("out")
    parser.add_argument("--min-cases", type=int, default=300, help="phantom: apparent-crossing cases to reach")
    parser.add_argument("--first-seed", type=int, default=TEST_SEED_START)
    parser.add_argument("--arcade-root", default="../shared/data/arcade")
    parser.add_argument("--split", default="val")
    parser.add_argument(
        "--genuine-only",
        action="store_true",
        help="phantom: only routes that pass a genuine crossing and do not overlap themselves",
    )
    args = parser.parse_args(argv)
    if args.source == "arcade-crossings":
        from angionav.planning.cases import read_cases

        print(arcade_crossing_counts(args.arcade_root, read_cases(args.out), args.split))
        return
    if args.source == "phantom":
        cases = phantom_cases(
            range(args.first_seed, args.first_seed + 100 * args.min_cases),
            min_cases=args.min_cases,
            genuine_only=args.genuine_only,
        )
    else:
        cases = arcade_cases(args.arcade_root, args.split)
    path = write_cases(args.out, cases)
    print(f"{len(cases)} cases ({sum(c.is_crossing_case for c in cases)} apparent-crossing) -> {path}")


if __name__ == "__main__":
    main()
