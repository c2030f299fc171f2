"""Image -> mask -> vessel graph -> route: the one place the stages meet.

``Pipeline.plan(image, source_xy, target_xy)`` runs segmentation (or takes a given mask), builds the vessel
graph on the model's grid, scores it with the reasoning model when there is one, plans the route, and maps
everything back to the image's own pixels. Users speak ``[x, y]`` (x = column); inside it is (row, col).
Every user mistake raises an :class:`~angionav.errors.AngionavError` (or the planners' ``PlanningError``)
with a one-line message. What a call returns, :class:`~angionav.outputs.PipelineResult`, and
:func:`~angionav.outputs.write_outputs`, which writes its overlay PNG and JSON record, live in ``outputs``.
"""

from __future__ import annotations

import dataclasses
import time
from typing import TYPE_CHECKING

import numpy as np
from scipy import ndimage

from angionav.data.io import MIN_SIDE, as_loaded, load_mask
from angionav.data.resize import Resize, plan_resize
from angionav.errors import ConfigError, NoVesselsError, PointError
from angionav.graph.build import build_vessel_graph
from angionav.graph.gaps import GapSettings
from angionav.graph.types import VesselGraph
from angionav.outputs import PipelineResult, route_decisions
from angionav.planning import (
    PLANNERS,
    GraphScores,
    PlannedRoute,
    PlanningError,
    concat_routes,
    plan_route,
    score_graph,
)
from angionav.planning.route_ends import join_ends_in_lumen
from angionav.segmentation.inference import Segmenter
from angionav.settings import (
    DEFAULT_MAX_IMAGE_PIXELS,
    check_planner_options,
    check_point,
    check_range,
    check_spacing,
    check_via,
)

if TYPE_CHECKING:
    from angionav.reasoning.loading import Reasoner

MIN_VESSEL_PIXELS = 20
"""Fewer mask pixels than this (model grid) count as "no vessels found"."""
MAX_VESSEL_FRACTION = 0.35
"""A vessel tree covers well under this share of an angiogram (ARCADE masks: 2-15 %); more is not a vessel tree."""
MIN_TREE_SPAN = 0.25
"""The largest connected vessel structure must span at least this share of the grid's longer side."""


def check_vessel_like(mask: np.ndarray, source: str, how: str) -> None:
    """Refuse a mask that is no vessel tree: speckle (pure noise through a segmenter) or a flood.

    A coronary tree is one thin, connected structure that runs across much of the image. Two tests, both
    on the model grid: the mask covers at most ``MAX_VESSEL_FRACTION`` of the image, and its largest
    8-connected component spans (bounding box) at least ``MIN_TREE_SPAN`` of the longer side.

    Raises:
        NoVesselsError: with the measured coverage or span.
    """
    fraction = float(mask.mean())
    if fraction > MAX_VESSEL_FRACTION:
        raise NoVesselsError(
            f"the {how} of {source} marks {fraction:.0%} of the image as vessel (a vessel tree "
            f"covers under {MAX_VESSEL_FRACTION:.0%}): not an angiogram, or pure noise"
        )
    labels, n = ndimage.label(mask, structure=np.ones((3, 3), bool))
    if n == 0:
        return
    sizes = np.bincount(labels.ravel())[1:]
    sl = ndimage.find_objects(labels)[int(np.argmax(sizes))]
    span = max(sl[0].stop - sl[0].start, sl[1].stop - sl[1].start) / max(mask.shape)
    if span < MIN_TREE_SPAN:
        raise NoVesselsError(
            f"no vessel tree found in {source}: the {how}'s largest connected structure spans "
            f"{span:.0%} of the image (at least {MIN_TREE_SPAN:.0%} expected; {n} fragments): "
            "pure noise or not an angiogram"
        )


def _via_names(via_xy: list) -> list[tuple[str, object]]:
    return [(f"via point {i + 1}", xy) for i, xy in enumerate(via_xy)]


class Pipeline:
    """Angiogram -> route.

    Args:
        segmenter: a trained Segmenter, or None when every call brings its own mask.
        graph_cfg: graph settings (``angionav.graph.dataset.DEFAULT_GRAPH_CFG`` keys: closing_radius,
            min_spur_length, cluster_max_length, spacing "pixels" | "sample", ...); a reasoning model's
            graphs must be built as in its training run.
        reasoner: a Reasoner (patch embedder + GAT) that scores graphs; needed by the ``gat*`` planners.
        planner: one of ``angionav.planning.PLANNERS``.
        max_point_distance_px: farthest a source/target may lie from the vessel mask (image pixels).
        uncertain_margin: a crossing is flagged when its probability is within this of 0.5.
        planner_options: extra keyword arguments of ``plan_route`` (``conf/planner/*.yaml`` options);
            ``snap_tolerance_px`` is ignored: ``max_point_distance_px`` sets it, in image pixels.
        input_size: square side of the model grid; None: the segmenter's, else the image's own size.
        gaps: ``angionav.graph.gaps.GapSettings`` keys (lengths in image pixels): gap edges over breaks of the
            mask and extensions of points off the mask within ``reach_px``; None: off.
        graph_cache: a dict shared by pipelines that plan the same images (Table III runs every planner on
            each case): a graph built from the same mask, image and settings is reused instead of rebuilt
            (the last few kept); None: every call builds its graph.
        route_mapper: a ``reasoning.route_map.RouteMapper``; needed by the ``route_map`` planner.
    """

    def __init__(
        self,
        segmenter: Segmenter | None,
        graph_cfg: dict | None = None,
        reasoner: Reasoner | None = None,
        planner: str = "gat_transitions",
        max_point_distance_px: float = 15.0,
        uncertain_margin: float = 0.15,
        planner_options: dict | None = None,
        input_size: int | None = None,
        max_image_pixels: int = DEFAULT_MAX_IMAGE_PIXELS,
        gaps: dict | None = None,
        graph_cache: dict | None = None,
        route_mapper=None,
    ) -> None:
        if planner not in PLANNERS:
            raise ConfigError(f"unknown planner '{planner}'; valid planners: {', '.join(PLANNERS)}")
        if planner.startswith("gat") and reasoner is None:
            raise ConfigError(
                f"planner '{planner}' needs a reasoning model: set reasoning_run=<run dir or .ckpt>, "
                "or choose planner=dijkstra or planner=heuristic"
            )
        if planner == "gat_ranked" and getattr(reasoner, "ranker", None) is None:
            raise ConfigError(
                "planner 'gat_ranked' needs a reasoning model with a route_ranker.json (as models/phantom_gat; "
                "fit one with python -m angionav.evaluation.ranking_data), or choose planner=gat_transitions"
            )
        if planner == "gat_verified" and getattr(reasoner, "verifier", None) is None:
            raise ConfigError(
                "planner 'gat_verified' needs a reasoning model with a route_verifier.pt (as models/phantom_gat; "
                "fit one with python -m angionav.evaluation.ranking_data --verifier), or choose planner=gat_ranked"
            )
        if planner == "route_map" and route_mapper is None:
            raise ConfigError(
                "planner 'route_map' needs a route model: set route_run=<a task=route_map run dir or model folder> "
                "(train one with python train.py task=route_map), or choose another planner"
            )
        self.segmenter, self.reasoner, self.planner = segmenter, reasoner, planner
        self.route_mapper = route_mapper
        self.graph_cache = graph_cache
        from angionav.graph.dataset import build_kwargs, graph_settings

        try:
            self.graph_cfg = graph_settings(graph_cfg)
        except ValueError as exc:
            raise ConfigError(f"graph: {exc}") from None
        self._build_kwargs = build_kwargs(self.graph_cfg)
        self.max_point_distance_px = check_range(max_point_distance_px, "max_point_distance_px", 0.0, low_open=True)
        self.uncertain_margin = check_range(uncertain_margin, "uncertain_margin", 0.0, 0.5)
        self.planner_options = dict(planner_options or {})
        self.planner_options.pop("snap_tolerance_px", None)  # set from max_point_distance_px (image pixels)
        check_planner_options(planner, self.planner_options)
        self.input_size = input_size if input_size is not None else (segmenter.input_size if segmenter else None)
        multiple = segmenter.size_multiple if segmenter else 1
        if self.input_size is not None:
            side = max(MIN_SIDE, multiple)
            if (
                isinstance(self.input_size, bool)
                or not isinstance(self.input_size, int)
                or self.input_size < side
                or self.input_size % multiple
            ):
                raise ConfigError(
                    f"input_size must be a whole number of pixels >= {side} and a multiple of {multiple} "
                    f"(the segmentation model's size divisor), got {self.input_size!r}"
                )
        if isinstance(max_image_pixels, bool) or not isinstance(max_image_pixels, int) or max_image_pixels < 1:
            raise ConfigError(f"max_image_pixels must be a positive whole number, got {max_image_pixels!r}")
        self.max_image_pixels = max_image_pixels
        try:
            self.gaps = GapSettings.from_dict(gaps) if gaps is not None else GapSettings(enabled=False)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"gaps: {exc}") from None

    @classmethod
    def from_config(cls, cfg) -> Pipeline:
        """Build from ``conf/plan.yaml``'s keys (segmentation_run, reasoning_run, planner, graph, ...)."""
        device = str(cfg.get("device") or "cpu")
        seg = (
            Segmenter.from_run(
                cfg.segmentation_run,
                device,
                cfg.get("threshold"),
                cfg.get("tile_size"),
                cfg.get("runtime") or "torch",
                cfg.get("tta"),
            )
            if cfg.get("segmentation_run")
            else None
        )
        rsn = None
        if cfg.get("reasoning_run") and str(cfg.planner.name).startswith("gat"):
            from angionav.reasoning.loading import Reasoner

            rsn = Reasoner.from_run(cfg.reasoning_run, device, cfg.get("patch_weights"))
        mapper = None
        if str(cfg.planner.name) == "route_map" and cfg.get("route_run"):
            from angionav.reasoning.route_map import RouteMapper

            mapper = RouteMapper.from_run(cfg.route_run, device)
        given = {k: v for k, v in dict(cfg.get("graph") or {}).items() if v is not None}  # null: the run's value
        graph_cfg = {**(rsn.graph_cfg if rsn else {}), **given}
        return cls(
            seg,
            graph_cfg,
            rsn,
            str(cfg.planner.name),
            cfg.max_point_distance_px,
            cfg.uncertain_margin,
            dict(cfg.planner.get("options") or {}),
            cfg.get("input_size"),
            int(cfg.get("max_image_pixels") or DEFAULT_MAX_IMAGE_PIXELS),
            cfg.get("gaps"),
            route_mapper=mapper,
        )

    def _check_point(
        self, name: str, xy, image_shape: tuple[int, int], mask_image: np.ndarray, limit: float | None = None
    ):
        """(row, col) of an [x, y] point inside the image and, unless ``limit`` is given (the gap stage checks
        the distance itself), within ``max_point_distance_px`` of the mask.

        The distance is measured on the image's own pixels (the mask as given or resized back), not on the
        model grid, so the number in the message is the one the user can check on the image.
        """
        x, y = check_point(xy, name)
        h, w = image_shape
        if not (0 <= x <= w - 1 and 0 <= y <= h - 1):
            raise PointError(f"{name} [{x:g}, {y:g}] is outside the {w}x{h} image")
        rr, cc = np.nonzero(mask_image)
        dist = float(np.sqrt(((rr - y) ** 2 + (cc - x) ** 2).min())) if rr.size else float("inf")
        if limit is None and dist > self.max_point_distance_px:
            raise PointError(
                f"{name} [{x:g}, {y:g}] is {dist:.1f} px from the nearest vessel (limit "
                f"{self.max_point_distance_px:g} px, max_point_distance_px): place it on a vessel"
            )
        return (y, x)

    def _leg(self, graph, a, b, scores, options, img_model, tolerance, route_fn, resize) -> PlannedRoute:
        """The route from model-grid point ``a`` to ``b``: this pipeline's planner, or ``route_fn``."""
        a, b = (float(a[0]), float(a[1])), (float(b[0]), float(b[1]))
        try:
            if route_fn is not None:
                return route_fn(graph, a, b, tolerance)
            return plan_route(
                graph,
                a,
                b,
                planner=self.planner,
                scores=scores,
                snap_tolerance_px=tolerance,
                **options,
                **({"ranker": getattr(self.reasoner, "ranker", None)} if self.planner == "gat_ranked" else {}),
                **(
                    {"verifier": getattr(self.reasoner, "verifier", None), "image": img_model}
                    if self.planner == "gat_verified"
                    else {}
                ),
            )
        except PlanningError as err:
            if resize.is_identity:
                raise
            h, w = resize.model_shape
            raise PlanningError(f"{err} (x, y on the model's {w}x{h} grid)") from None

    def _segment(self, img_model: np.ndarray, mask, shape: tuple[int, int], resize: Resize):
        """(mask on the image grid, mask on the model grid, probabilities on the model grid or None), from the
        given mask or from the segmenter."""
        if mask is not None:
            mask_image = load_mask(mask, shape, self.max_image_pixels)
            return mask_image, resize.mask_to_model(mask_image), None
        if self.segmenter is None:
            raise ConfigError("no segmentation model configured (segmentation_run=null): give mask=<file>")

        def segment():
            probs = self.segmenter.predict_probs(img_model)
            # Probabilities, not the binary mask, are resized back: the outline stays smooth and in place.
            back = Resize(resize.model_shape, resize.original_shape)
            return back.image_to_model(probs) >= self.segmenter.threshold, probs >= self.segmenter.threshold, probs

        # Pipelines sharing a graph_cache (one per Table III variant) segment each image once.
        key = ("segmentation", id(self.segmenter), self.segmenter.threshold, tuple(resize.original_shape))
        return self._cached(key, (img_model,), segment)

    def _repair(
        self,
        img_model: np.ndarray,
        mask_model: np.ndarray,
        probs: np.ndarray | None,
        points: list,
        far: np.ndarray,
        resize: Resize,
        mask_image: np.ndarray,
    ):
        """The gap stage (``angionav.graph.gaps``): gap edges over breaks of the mask, then a minimal path for each
        point farther than ``max_point_distance_px`` from it, or than ``gaps.extend_near_px`` (such a near point is
        snapped when no plausible path exists) (on a given mask only with ``gaps.given_masks``). Returns (painted mask, painted-kind map, probabilities
        (model grid), number of gap edges); the mask unchanged when gaps are off."""
        from dataclasses import replace

        from angionav.graph import gaps as G

        if not self.gaps.enabled or (probs is None and not self.gaps.given_masks):
            return mask_model, None, probs, 0
        standin = probs is None
        if standin:  # a given mask: the image's vesselness stands in for the model's probabilities
            probs = G.vesselness_probability(img_model, mask_model)
        guide = {}

        def guided() -> np.ndarray:
            """The probabilities the repair paths follow where the mask does not carry the route as it is: the
            model's, raised to the image's vesselness where that is higher (``gaps.vesselness_weight``); computed
            once, only when needed."""
            if "p" not in guide:
                w = self.gaps.vesselness_weight
                v = None if w <= 0 else probs if standin else G.vesselness_probability(img_model, mask_model)
                guide["p"] = probs if v is None else np.maximum(probs, w * v)
            return guide["p"]

        scale = max(resize.factor)
        settings = replace(
            self.gaps,
            max_gap_px=self.gaps.max_gap_px * scale,
            reach_px=self.gaps.reach_px * scale,
            connect_px=self.gaps.connect_px * scale,
        )
        closing = int(self.graph_cfg.get("closing_radius", 1))
        ends = [resize.rc_to_model(rc) for _, _, rc in points]
        cells = [tuple(np.clip(np.round(e).astype(int), 0, np.array(far.shape) - 1)) for e in ends]
        near_px = self.gaps.extend_near_px
        extend = [far[rc] > self.max_point_distance_px or 0 < near_px < far[rc] for rc in cells]
        broken = any(extend) or G.on_different_pieces(mask_model, *ends, closing)
        # the image's vesselness guides every repair path of a route the mask does not carry as it is
        bridges = G.find_gap_bridges(mask_model, guided() if broken else probs, settings, closing)
        painted, kinds = G.paint(mask_model, bridges, settings.paint_radius)
        extensions = []
        kinds_of_end = (G.SOURCE_EXTENSION, G.TARGET_EXTENSION)
        for (name, xy, _), end, (r, c), kind, wanted in zip(points, ends, cells, kinds_of_end, extend):
            near = far[r, c] <= self.max_point_distance_px  # near enough to be snapped without an extension
            if not wanted or (near and not self.gaps.extend_points):
                continue
            if not self.gaps.extend_points:
                self._check_point(name, xy, resize.original_shape, mask_image)  # the plain one-line error
            try:
                extensions.append(G.extend_point(painted, guided(), end, kind, settings, closing))
            except G.NoVesselPath as err:
                if near:  # gaps.extend_near_px: no plausible extension, so it is snapped as before
                    continue
                raise PointError(
                    f"{name} [{xy[0]:g}, {xy[1]:g}] is {far[r, c]:.1f} px from the nearest vessel: "
                    f"{err.reason} (gaps.reach_px, in image px)"
                ) from None
        if extensions:
            painted, ext_kinds = G.paint(painted, extensions, settings.paint_radius)
            kinds = np.where(kinds > 0, kinds, ext_kinds)
        link = None
        if settings.connect_px > 0 and G.on_different_pieces(painted, ends[0], ends[1], closing):
            link = G.connect_points(painted, guided(), ends[0], ends[1], settings, closing)
        if link is not None:  # source and target were still on different pieces
            bridges.append(link)
            painted, link_kinds = G.paint(painted, [link], settings.paint_radius)
            kinds = np.where(kinds > 0, kinds, link_kinds)
        return painted, kinds, probs, len(bridges)

    def settings(self, mask_given: bool) -> dict:
        """The settings a route was made with (JSON-ready): "mask" ("given" or "segmented"), "segmentation" (the
        segmenter's run id, threshold, tile size, tta and runtime; None for a given mask), "reasoning_run" (its id,
        for the gat planners), with ``gat_verified`` "verifier_temperature" (that of its route choice probability),
        "planner_options", "gaps" (``GapSettings``) and "graph" (the build settings)."""
        seg = self.segmenter
        segmentation = None
        if seg is not None and not mask_given:
            segmentation = {
                "run_id": seg.run_id,
                "threshold": float(seg.threshold),
                "input_size": seg.input_size,
                "tile_size": seg.tile_size,
                "tta": seg.tta,
                "runtime": "onnxruntime" if type(seg.net).__name__ == "OnnxNet" else "torch",
            }
        uses_reasoner = self.planner.startswith("gat") and self.reasoner is not None
        verifier = getattr(self.reasoner, "verifier", None) if self.planner == "gat_verified" else None
        return {
            "mask": "given" if mask_given else "segmented",
            "segmentation": segmentation,
            "reasoning_run": getattr(self.reasoner, "run_id", "") if uses_reasoner else None,
            **({"verifier_temperature": float(verifier.temperature)} if verifier is not None else {}),
            "planner_options": {k: v for k, v in self.planner_options.items() if _plain(v)},
            "gaps": dataclasses.asdict(self.gaps),
            "graph": {k: v for k, v in self._build_kwargs.items() if _plain(v)},
        }

    def _cached(self, key: tuple, arrays: tuple[np.ndarray, ...], make):
        """``make()``, or its value from ``graph_cache`` when ``key`` and the bytes of ``arrays`` were seen
        before (the last few kept)."""
        if self.graph_cache is None:
            return make()
        import hashlib

        digest = hashlib.sha1()
        for arr in arrays:
            arr = np.ascontiguousarray(arr)
            digest.update(str((arr.shape, arr.dtype.str)).encode())
            digest.update(arr.tobytes())
        full = (*key, digest.hexdigest())
        if full not in self.graph_cache:
            while len(self.graph_cache) >= 8:
                self.graph_cache.pop(next(iter(self.graph_cache)))
            self.graph_cache[full] = make()
        return self.graph_cache[full]

    def _graph(self, mask_model: np.ndarray, spacing, img_model: np.ndarray, cache: bool = True) -> VesselGraph:
        """The vessel graph of the model-grid mask (from ``graph_cache`` when the same mask, image and settings
        were built before)."""

        def make():
            return build_vessel_graph(mask_model, spacing, image=img_model, **self._build_kwargs)

        if not cache:
            return make()
        key = ("graph", tuple(float(s) for s in spacing), tuple(sorted(self._build_kwargs.items())))
        return self._cached(key, (mask_model.astype(bool), img_model), make)

    def plan(
        self,
        image,
        source_xy,
        target_xy,
        mask=None,
        frame: int | None = None,
        spacing: tuple[float, float] | None = None,
        scores_fn=None,
        route_fn=None,
        via_xy=None,
    ) -> PipelineResult:
        """Plan a route on one angiogram.

        Args:
            image: file path (PNG/JPEG/TIFF/DICOM) or (H, W) float array in [0, 1].
            source_xy, target_xy: [x, y] image pixels (x = column).
            mask: optional vessel mask (path or (H, W) array); replaces segmentation.
            frame: frame of a multi-frame file (None: the darkest frame).
            spacing: (s_row, s_col) mm per pixel; overrides the file's header.
            scores_fn: graph -> GraphScores replacing the reasoner's (Table III's ground-truth-label rows).
            route_fn: ``(graph, source_rc, target_rc, snap_tolerance_px) -> PlannedRoute`` on the model grid,
                replacing the planner's search (Table III's ceilings and random walk: routes of known edge
                costs on the same graph); None: ``plan_route`` with this pipeline's planner.
            via_xy: optional [[x, y], ...] points the route must pass, in order (where the target alone does not
                say which vessel is meant: a point on that vessel before it); each within
                ``max_point_distance_px`` of the mask (the gap stage extends only the source and the target).
                The route is planned leg by leg on the same graph and scores, and joined.
        Raises:
            AngionavError subclasses (incl. PlanningError), each with a one-line message.
        """
        t = {"start": time.perf_counter()}
        via_xy = check_via(via_xy)
        for name, xy in (("source", source_xy), ("target", target_xy), *_via_names(via_xy)):
            check_point(xy, name)  # two finite numbers, before any file is read
        spacing = check_spacing(spacing)
        if frame is not None and (isinstance(frame, bool) or not isinstance(frame, (int, np.integer))):
            raise ConfigError(f"frame must be a whole number (or null for the darkest frame), got {frame!r}")
        loaded = as_loaded(image, frame, self.max_image_pixels)
        img, source = loaded.image, loaded.path
        spacing, how = (spacing, "given") if spacing is not None else (loaded.spacing, loaded.spacing_source)
        multiple = self.segmenter.size_multiple if self.segmenter else 1
        resize = plan_resize(img.shape, self.input_size, multiple)
        img_model = resize.image_to_model(img)
        t["load"] = time.perf_counter()
        mask_image, mask_model, probs_model = self._segment(img_model, mask, img.shape, resize)
        t["segmentation"] = time.perf_counter()
        if mask_model.sum() < MIN_VESSEL_PIXELS:
            raise NoVesselsError(
                f"no vessels found in {source} ({int(mask_model.sum())} vessel pixels): "
                "check that it is an angiogram with contrast-filled vessels"
            )
        check_vessel_like(mask_model, source, "given mask" if mask is not None else "segmentation")
        f = resize.factor
        far = self._cached(
            ("far", tuple(f)),
            (mask_model.astype(bool),),
            lambda: ndimage.distance_transform_edt(~mask_model, sampling=(1.0 / f[0], 1.0 / f[1])),
        )
        repair = self.gaps.enabled and (probs_model is not None or self.gaps.given_masks)
        limit = np.inf if repair else None  # the gap stage checks the distance itself
        src_rc = self._check_point("source", source_xy, img.shape, mask_image, limit)
        tgt_rc = self._check_point("target", target_xy, img.shape, mask_image, limit)
        via_rc = [self._check_point(name, xy, img.shape, mask_image) for name, xy in _via_names(via_xy)]
        mask_model, kind_map, probs_model, n_gaps = self._repair(
            img_model,
            mask_model,
            probs_model,
            [("source", source_xy, src_rc), ("target", target_xy, tgt_rc)],
            far,
            resize,
            mask_image,
        )
        t["gaps"] = time.perf_counter()
        # Lengths are reported in mm (or image pixels); the graph's own units follow the model's training.
        spacing_model = resize.spacing_to_model(spacing)
        graph_spacing = spacing_model if self.graph_cfg["spacing"] == "sample" else (1.0, 1.0)
        graph = self._graph(mask_model, graph_spacing, img_model, cache=kind_map is None)
        if kind_map is not None:
            from angionav.graph.gaps import annotate_edges

            annotate_edges(graph, kind_map, probs_model)
        t["graph"] = time.perf_counter()
        if graph.num_edges == 0:
            raise NoVesselsError(f"the vessel mask of {source} has no centreline long enough to build a graph")
        src_m, tgt_m = resize.rc_to_model(src_rc), resize.rc_to_model(tgt_rc)
        stops = [src_m, *(resize.rc_to_model(rc) for rc in via_rc), tgt_m]
        scores, t["patches"] = None, t["graph"]
        if scores_fn is not None:
            scores = scores_fn(graph)
        elif self.reasoner is not None and self.planner.startswith("gat"):
            data = self.reasoner.graph_data(graph, img_model)
            t["patches"] = time.perf_counter()
            scores = score_graph(self.reasoner.net, graph, data)
        elif self.planner == "route_map" and route_fn is None:
            from angionav.reasoning.route_map import route_pixel_costs

            prob = self.route_mapper.prob(img_model, mask_model, src_m, tgt_m)
            scores = GraphScores(np.ones(graph.num_edges), pixel_cost=route_pixel_costs(graph.edge_paths, prob))
        t["gat"] = time.perf_counter()
        radius = self._cached(
            ("radius",), (mask_model.astype(bool),), lambda: float(ndimage.distance_transform_edt(mask_model).max())
        )
        options = dict(self.planner_options)
        if self.gaps.enabled:
            options.setdefault("gap_cost_factor", self.gaps.cost_factor)
        tolerance = self.max_point_distance_px * max(f) + radius + 1.5
        legs = []
        for a, b in zip(stops[:-1], stops[1:]):
            legs.append(self._leg(graph, a, b, scores, options, img_model, tolerance, route_fn, resize))
            join_ends_in_lumen(
                legs[-1],
                graph,
                a,
                b,
                float(self.planner_options.get("smoothing_sigma_px", 2.0)),
                off_mask_px=self.gaps.extend_near_px * max(f),  # image pixels -> the model's grid
            )
        route = legs[0] if len(legs) == 1 else concat_routes(legs)
        t["planning"] = time.perf_counter()
        route_rc = resize.rc_to_original(route.smoothed_path)
        steps = np.diff(route.pixel_path.astype(np.float64), axis=0) * np.asarray(spacing_model)
        length = float(np.linalg.norm(steps, axis=1).sum())
        crossings = route_decisions(route, resize, self.uncertain_margin)
        off_mask = []
        if kind_map is not None:
            from angionav.graph.gaps import route_off_mask_parts

            f_len = 1.0 / max(f)
            for part in route_off_mask_parts(route.pixel_path, kind_map, probs_model):
                off_mask.append(
                    {
                        **part,
                        "length_px": part["length_px"] * f_len,
                        "rc": resize.rc_to_original(route.pixel_path[part["start"] : part["end"] + 1]),
                    }
                )
        keys = ("load", "segmentation", "gaps", "graph", "patches", "gat", "planning")
        timings = {k: t[k] - t[prev] for prev, k in zip(("start", *keys), keys)}
        timings["total"] = t["planning"] - t["start"]
        return PipelineResult(
            source=source,
            image=img,
            mask=mask_image,
            graph=graph,
            route=route,
            route_rc=route_rc,
            route_pixels_rc=np.round(resize.rc_to_original(route.pixel_path)).astype(np.int64),
            source_rc=src_rc,
            target_rc=tgt_rc,
            length=length,
            length_unit="mm" if spacing is not None else "px",
            spacing=spacing,
            spacing_source=how,
            resize=resize,
            crossings=crossings,
            frame=loaded.frame,
            timings=timings,
            off_mask=off_mask,
            gap_edges=n_gaps,
            via_rc=via_rc,
            settings=self.settings(mask_given=mask is not None),
        )


def _plain(value) -> bool:
    """A JSON-ready setting: None, a bool, number or string, or a list / tuple of them."""
    if isinstance(value, (list, tuple)):
        return all(_plain(v) for v in value)
    return value is None or isinstance(value, (bool, int, float, str))
