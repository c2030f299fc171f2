"""Result tables: seed aggregation, Wilson intervals, and CSV + booktabs LaTeX writers.

The CSV keeps raw numbers (fractions in [0, 1], FPS, pixel distances) for later analysis; the LaTeX
shows formatted text (percentages, ``mean ± std``) as a ``tabular`` inside a ``table`` float, ready
to ``\\input`` into a paper that loads ``booktabs``. The LaTeX is rendered by pandas' ``Styler.to_latex``
(``hrules=True`` for booktabs rules) with its LaTeX escaping (``Styler.format(escape="latex")``).
"""

from __future__ import annotations

import math
import re
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

Row = Mapping[str, Any]
_UNICODE_LATEX = {"±": r"$\pm$", "×": r"$\times$", "–": "--", "<": r"\textless{}", ">": r"\textgreater{}"}
"""What pandas' LaTeX escaping leaves alone but an OT1-encoded paper would mis-set, applied after it."""


def wilson_interval(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion k / n (z = 1.96: 95 %), as fractions in [0, 1].

    Unlike the normal approximation it stays inside [0, 1] and is not degenerate at k = 0 or k = n,
    which matters for 20-case tables such as Table III. Computed by scipy (``binomtest(k, n).proportion_ci(
    method="wilson")``, at the confidence level that ``z`` gives).
    """
    if n <= 0:
        raise ValueError(f"a rate needs at least one case, got n={n}")
    if not 0 <= k <= n:
        raise ValueError(f"successes must lie in [0, n], got k={k}, n={n}")
    from scipy.stats import binomtest, norm

    ci = binomtest(k, n).proportion_ci(confidence_level=2 * norm.cdf(z) - 1, method="wilson")
    return max(0.0, float(ci.low)), min(1.0, float(ci.high))


def rate_cell(k: int, n: int, z: float = 1.96) -> str:
    """``19 / 20 (95.0%) [76.4, 99.1]``: successes / cases, rate and Wilson interval in percent."""
    lo, hi = wilson_interval(k, n, z)
    return f"{k} / {n} ({100 * k / n:.1f}%) [{100 * lo:.1f}, {100 * hi:.1f}]"


def rate_row(name: str, successes: Mapping[str, int], n: int, z: float = 1.96) -> dict[str, Any]:
    """One Table III row: for each metric (e.g. ``disambiguation``, ``arrival``) its count, rate and interval.

    Returns ``{"method": name, "cases": n, "<m>_successes": k, "<m>_rate": k/n, "<m>_lo": lo, "<m>_hi": hi,
    "<m>": rate_cell(k, n)}`` for every metric ``m`` of ``successes``; rates are fractions.
    """
    row: dict[str, Any] = {"method": name, "cases": n}
    for metric, k in successes.items():
        lo, hi = wilson_interval(k, n, z)
        row.update(
            {
                f"{metric}_successes": k,
                f"{metric}_rate": k / n,
                f"{metric}_lo": lo,
                f"{metric}_hi": hi,
                metric: rate_cell(k, n, z),
            }
        )
    return row


def aggregate_seeds(
    rows: Sequence[Row], metrics: Sequence[str], by: str = "run_name", seed_key: str = "seed"
) -> list[dict[str, Any]]:
    """Collapse rows that differ only in seed into one row per ``by`` value (first-appearance order).

    Each output row keeps the first row's other fields, gets ``seeds`` (the count), ``<m>`` (mean) and
    ``<m>_std`` (sample standard deviation, ddof = 1; NaN for a single seed) for every metric.
    Two rows with the same ``by`` and seed are refused: they are the same run evaluated twice.
    """
    pairs = Counter((row[by], row.get(seed_key)) for row in rows)
    duplicates = [f"{name} seed {seed}" for (name, seed), count in pairs.items() if count > 1]
    if duplicates:
        raise ValueError(f"the same run appears more than once: {', '.join(duplicates)}")
    groups: dict[Any, list[Row]] = {}
    for row in rows:
        groups.setdefault(row[by], []).append(row)
    out = []
    for members in groups.values():
        merged = {k: v for k, v in members[0].items() if k not in metrics and k != seed_key}
        merged["seeds"] = len(members)
        for key in PROVENANCE:  # every seed's run stays named (provenance), not only the first's
            if key in members[0]:
                merged[key] = ", ".join(dict.fromkeys(str(m[key]) for m in members))
        for metric in metrics:
            values = np.array([float(m[metric]) for m in members if m.get(metric) is not None], dtype=float)
            merged[metric] = float(values.mean()) if len(values) else math.nan
            merged[f"{metric}_std"] = float(values.std(ddof=1)) if len(values) > 1 else math.nan
        out.append(merged)
    return out


def format_mean_std(mean: float, std: float | None = None, scale: float = 1.0, digits: int = 1) -> str:
    """``93.1 ± 0.4`` (``scale=100`` turns fractions into percent); the mean alone when std is NaN/None."""
    if mean is None or (isinstance(mean, float) and math.isnan(mean)):
        return "–"
    text = f"{mean * scale:.{digits}f}"
    if std is not None and not math.isnan(std):
        text += f" ± {std * scale:.{digits}f}"
    return text


def _unicode_to_latex(text: str) -> str:
    """``±`` and ``×`` in math mode, ``–`` as ``--``, ``<`` / ``>`` as text symbols (on escaped text)."""
    return "".join(_UNICODE_LATEX.get(ch, ch) for ch in str(text))


def latex_escape(text: str) -> str:
    """Escape LaTeX's special characters as ``Styler.format(escape="latex")`` does (and render ± and × in
    math mode); for the captions, which the Styler passes through unescaped."""
    text = " ".join(str(text).splitlines())
    one_cell = (
        pd.DataFrame([[text]], dtype=object)
        .style.hide(axis="index")
        .hide(axis="columns")
        .format(escape="latex", formatter=_unicode_to_latex)
        .to_latex()
    )
    # three lines: \begin{tabular}{l}, the cell followed by " \\", \end{tabular}
    return one_cell.splitlines()[1].removesuffix(r" \\")


def describe_constants(rows: Sequence[Row], keys: Mapping[str, str]) -> str:
    """Sentence of the fields that are the same in every row, e.g. ``Dataset: arcade; split: val.``

    ``keys`` maps a row field to its label. Fields that vary between rows are left out (they are
    columns of the CSV).
    """
    parts = []
    for key, label in keys.items():
        values = {str(row.get(key)) for row in rows}
        if len(values) == 1 and None not in {row.get(key) for row in rows}:
            parts.append(f"{label}: {values.pop()}")
    return ("; ".join(parts) + ".") if parts else ""


PROVENANCE = {"segmentation_run": "segmentation run", "reasoning_run": "reasoning run"}
"""Row fields naming the models behind a row; each has a ``<field>``'s ``config_hash`` companion."""


def describe_provenance(rows: Sequence[Row]) -> str:
    """Caption sentence of where the rows come from: the evaluating commit and every model run (id and config
    hash) that produced any row, e.g. ``Commit 1a2b3c4; segmentation run seg/x-1f2e (config 1f2e...).``"""
    parts = []
    commits = sorted({str(r["commit"]) for r in rows if r.get("commit")})
    if commits:
        parts.append("commit " + ", ".join(commits))
    for key, label in PROVENANCE.items():
        hash_key = key.replace("_run", "_config_hash")
        runs = dict.fromkeys((str(r[key]), str(r.get(hash_key) or "")) for r in rows if r.get(key))
        if runs:
            parts.append(
                f"{label}{'s' if len(runs) > 1 else ''} "
                + ", ".join(f"{run} (config {h})" if h else run for run, h in runs)
            )
    tta = sorted({str(r["segmentation_tta"]) for r in rows if r.get("segmentation_tta") not in (None, "", "none")})
    if tta:
        parts.append("segmentation test-time augmentation " + ", ".join(tta))
    built = sorted({str(r["graph_build"]) for r in rows if r.get("graph_build")})
    if built:
        parts.append("graphs built with " + " | ".join(built))
    return ("Produced by " + "; ".join(parts) + ".") if parts else ""


def _default_format(value: Any) -> str:
    if isinstance(value, (float, np.floating)):
        return "–" if math.isnan(value) else f"{value:.3f}"
    return str(value)


def to_latex(
    rows: Sequence[Row],
    columns: Sequence[str],
    headers: Mapping[str, str] | None = None,
    caption: str | None = None,
    label: str | None = None,
    formatters: Mapping[str, Callable[[Row], str]] | None = None,
) -> str:
    """A booktabs ``tabular`` (first column left, others centred) in a ``table`` float, by ``Styler.to_latex``.

    ``formatters[column](row)`` gives a cell's plain text (it may combine fields, e.g. mean and std);
    other cells use ``str`` (floats: 3 decimals). Every header, cell and the caption is escaped.
    """
    headers, formatters = dict(headers or {}), dict(formatters or {})
    labels = [str(headers.get(c, c)) for c in columns]
    if len(set(labels)) != len(labels):
        raise ValueError(f"two columns share a header: {labels}")
    cells = [
        [formatters[c](row) if c in formatters else _default_format(row.get(c, "")) for c in columns] for row in rows
    ]
    styler = (
        pd.DataFrame(cells, columns=labels, dtype=object)
        .style.hide(axis="index")
        .format(escape="latex", formatter=_unicode_to_latex)
        .format_index(escape="latex", formatter=_unicode_to_latex, axis=1)
    )
    return styler.to_latex(
        column_format="l" + "c" * (len(columns) - 1),
        hrules=True,
        environment="table",
        position="!htbp",
        position_float="centering",
        caption=latex_escape(caption) if caption else None,
        label=label,
    )


def write_table(
    rows: Sequence[Row],
    name: str,
    out_dir: str | Path = "experiments/results",
    columns: Sequence[str] | None = None,
    headers: Mapping[str, str] | None = None,
    caption: str | None = None,
    formatters: Mapping[str, Callable[[Row], str]] | None = None,
    label: str | None = None,
) -> tuple[Path, Path]:
    """Write ``<out_dir>/<name>.csv`` (every field of every row) and ``<name>.tex`` (``columns`` only).

    Returns (csv_path, tex_path). ``columns`` defaults to every field; ``label`` to ``tab:<name>``.
    """
    if not rows:
        raise ValueError(f"table '{name}' has no rows")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    frame = pd.DataFrame([dict(r) for r in rows])
    csv_path, tex_path = out_dir / f"{name}.csv", out_dir / f"{name}.tex"
    frame.to_csv(csv_path, index=False)
    columns = list(columns) if columns is not None else list(frame.columns)
    tex_path.write_text(to_latex(rows, columns, headers, caption, label or f"tab:{name}", formatters))
    return csv_path, tex_path


def tabular_cells(tex: str) -> list[list[str]]:
    """Cells of every row of the single booktabs ``tabular`` in ``tex`` (header first), stripped.

    Raises ``ValueError`` when the structure is broken: not exactly one tabular, rules out of order,
    a row not ended by ``\\\\`` or with a cell count different from the column spec.
    """
    if tex.count(r"\begin{tabular}") != 1 or tex.count(r"\end{tabular}") != 1:
        raise ValueError("expected exactly one tabular environment")
    spec = re.search(r"\\begin\{tabular\}\{([^}]*)\}", tex)
    rules = [tex.find(rule) for rule in (r"\toprule", r"\midrule", r"\bottomrule")]
    if spec is None or min(rules) < 0 or rules != sorted(rules):
        raise ValueError(r"expected a column spec and \toprule < \midrule < \bottomrule")
    ncols = len(spec.group(1).replace(" ", "").replace("|", ""))
    body = tex.split(r"\toprule", 1)[1].split(r"\bottomrule", 1)[0].replace(r"\midrule", "")
    rows = []
    for line in filter(None, (line.strip() for line in body.splitlines())):
        if not line.endswith(r"\\"):
            raise ValueError(f"row not ended by \\\\: {line}")
        cells = [c.strip() for c in re.split(r"(?<!\\)&", line[:-2])]
        if len(cells) != ncols:
            raise ValueError(f"{len(cells)} cells for {ncols} columns: {line}")
        rows.append(cells)
    return rows


RATE_HEADERS = {
    "method": "Method",
    "dataset": "Data",
    "masks": "Masks",
    "disambiguation": "Disambiguation success (successes / cases)",
    "arrival": "Target arrival (successes / cases)",
}


def write_rate_table(
    rows: Sequence[Row],
    name: str = "table3",
    out_dir: str | Path = "experiments/results",
    metrics: Sequence[str] = ("disambiguation", "arrival"),
    keys: Sequence[str] = ("method", "dataset", "masks"),
    headers: Mapping[str, str] | None = None,
) -> tuple[Path, Path]:
    """Table III: rows of :func:`rate_row` (plus any ``dataset`` / ``masks`` fields) as CSV and LaTeX.

    The LaTeX shows ``keys`` present in the rows, then each metric's ``k / n (rate%) [lo, hi]`` cell.
    """
    if not rows:
        raise ValueError(f"table '{name}' has no rows")
    columns = [k for k in keys if k in rows[0]] + [m for m in metrics if m in rows[0]]
    caption = ("Successful cases / total cases (rate) with 95% Wilson intervals. " + describe_provenance(rows)).strip()
    return write_table(
        rows, name, out_dir, columns=columns, headers={**RATE_HEADERS, **dict(headers or {})}, caption=caption
    )


def put_rate(row: dict, name: str, k: int, n: int) -> None:
    """``<name>_successes``, ``_n``, ``_rate``, ``_lo``, ``_hi`` and the formatted cell (``– / 0`` when n = 0)."""
    lo, hi = wilson_interval(k, n) if n else (float("nan"), float("nan"))
    row.update(
        {
            f"{name}_successes": int(k),
            f"{name}_n": int(n),
            f"{name}_rate": k / n if n else float("nan"),
            f"{name}_lo": lo,
            f"{name}_hi": hi,
            name: rate_cell(k, n) if n else "– / 0",
        }
    )
