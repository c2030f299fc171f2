"""Feature-group selection on the graph package's ``VesselData`` (see ``angionav.graph.graph_data``)."""

from __future__ import annotations

from angionav.graph.graph_data import feature_columns


def select_features(data, use_geometry: bool = True, use_patches: bool = True):
    """``data`` with ``x`` keeping the geometry columns and/or the patch columns (``patch*`` names): a copy when
    columns are dropped, ``data`` itself when all are kept.

    Raises:
        ValueError: both groups off, or nothing left (e.g. patches only on graphs that carry none).
    """
    if not (use_geometry or use_patches):
        raise ValueError("at least one feature group (geometry or patches) must be on")
    names = list(data.feature_names)
    keep = sorted(
        (feature_columns(names, "geometry") if use_geometry else [])
        + (feature_columns(names, "patches") if use_patches else [])
    )
    if not keep:
        raise ValueError(
            f"no node features left with use_geometry={use_geometry}, use_patches={use_patches}; "
            f"the graphs carry {len(names)} columns, none of them patch embeddings"
            if use_patches
            else "no geometry columns in these graphs"
        )
    if len(keep) == len(names):
        return data  # nothing to drop: no copy on the inference hot path
    out = data.clone()
    out.x = data.x[:, keep]
    out.feature_names = [names[k] for k in keep]
    return out
