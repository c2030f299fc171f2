"""Result tables: Wilson intervals against known values, seed aggregation, CSV + booktabs LaTeX."""

from __future__ import annotations

import math
import re
import shutil
import subprocess
from pathlib import Path

import pandas as pd
import pytest

from angionav.evaluation.tables import (
    aggregate_seeds,
    describe_constants,
    format_mean_std,
    latex_escape,
    rate_cell,
    rate_row,
    tabular_cells,
    wilson_interval,
    write_table,
)
from angionav.runs import git_commit


def assert_wellformed(tex: str, n_rows: int) -> list[list[str]]:
    rows = tabular_cells(tex)  # raises on a row whose cell count differs from the column spec
    assert len(rows) == n_rows + 1  # header + data
    return rows


@pytest.mark.parametrize(
    "k, n, lo, hi",
    [
        (19, 20, 0.7639, 0.9911),  # Table III's 95 %: worked by hand, z = 1.96
        (12, 20, 0.3866, 0.7812),
        (0, 10, 0.0, 0.2775),  # k = 0: upper bound z^2 / (n + z^2)
        (10, 10, 0.7225, 1.0),  # k = n: lower bound n / (n + z^2)
    ],
)
def test_wilson_interval_known_values(k, n, lo, hi):
    got_lo, got_hi = wilson_interval(k, n)
    assert got_lo == pytest.approx(lo, abs=1e-4)
    assert got_hi == pytest.approx(hi, abs=1e-4)


def test_wilson_interval_refuses_impossible_counts():
    with pytest.raises(ValueError, match="at least one case"):
        wilson_interval(0, 0)
    with pytest.raises(ValueError, match=r"\[0, n\]"):
        wilson_interval(21, 20)


def test_rate_row_fields():
    row = rate_row("GAT", {"disambiguation": 19, "arrival": 18}, 20)
    assert row["method"] == "GAT" and row["cases"] == 20
    assert row["disambiguation"] == "19 / 20 (95.0%) [76.4, 99.1]"
    assert row["arrival_successes"] == 18 and row["arrival_rate"] == pytest.approx(0.9)
    lo, hi = wilson_interval(18, 20)
    assert (row["arrival_lo"], row["arrival_hi"]) == (lo, hi)
    assert rate_cell(12, 20) == "12 / 20 (60.0%) [38.7, 78.1]"


def test_aggregate_seeds_mean_and_sample_std():
    rows = [
        {"run_name": "unet", "seed": 0, "dice": 0.80, "fps": 10.0, "split": "val"},
        {"run_name": "scarunet", "seed": 0, "dice": 0.90, "fps": 5.0, "split": "val"},
        {"run_name": "unet", "seed": 1, "dice": 0.84, "fps": 12.0, "split": "val"},
        {"run_name": "unet", "seed": 2, "dice": 0.88, "fps": 14.0, "split": "val"},
    ]
    out = aggregate_seeds(rows, metrics=["dice", "fps"])
    assert [r["run_name"] for r in out] == ["unet", "scarunet"]  # first-appearance order
    unet, scar = out
    assert unet["seeds"] == 3 and unet["split"] == "val" and "seed" not in unet
    assert unet["dice"] == pytest.approx(0.84)
    assert unet["dice_std"] == pytest.approx(0.04)  # deviations -0.04, 0, 0.04: sqrt(0.0032 / 2)
    assert unet["fps_std"] == pytest.approx(2.0)
    assert scar["seeds"] == 1 and math.isnan(scar["dice_std"])


def test_aggregate_seeds_refuses_duplicates():
    rows = [{"run_name": "unet", "seed": 0, "dice": 0.8}, {"run_name": "unet", "seed": 0, "dice": 0.7}]
    with pytest.raises(ValueError, match="unet seed 0"):
        aggregate_seeds(rows, metrics=["dice"])


def test_format_mean_std():
    assert format_mean_std(0.9312, 0.0041, scale=100) == "93.1 ± 0.4"
    assert format_mean_std(0.9312, math.nan, scale=100) == "93.1"
    assert format_mean_std(58.26, None, digits=0) == "58"


def test_latex_escape():
    assert latex_escape("scarunet-no_simam") == r"scarunet-no\_simam"
    assert latex_escape("95% & #1") == r"95\% \& \#1"
    assert latex_escape("93.1 ± 0.4") == r"93.1 $\pm$ 0.4"
    assert latex_escape("a<b {x}^2 – c") == r"a\textless{}b \{x\}\textasciicircum 2 -- c"


def test_describe_constants_keeps_only_shared_fields():
    rows = [
        {"dataset": "arcade", "split": "val", "commit": "abc"},
        {"dataset": "arcade", "split": "test", "commit": "abc"},
    ]
    assert (
        describe_constants(rows, {"dataset": "Dataset", "split": "split", "commit": "commit"})
        == "Dataset: arcade; commit: abc."
    )


def test_git_commit_outside_a_repository(tmp_path: Path):
    assert git_commit(tmp_path) == "unknown"


def test_git_commit_of_this_repository(repo_root: Path):
    if not (repo_root / ".git").exists():
        pytest.skip("not a git checkout")
    assert re.fullmatch(r"[0-9a-f]{4,40}(\+dirty)?", git_commit(repo_root))


def test_write_table_csv_and_latex(tmp_path: Path):
    rows = [
        {"run_name": "unet", "dice": 0.894, "dice_std": 0.01, "fps": 68.2, "dataset": "arcade"},
        {"run_name": "scarunet-no_simam", "dice": 0.92, "dice_std": math.nan, "fps": 60.0, "dataset": "arcade"},
    ]
    csv_path, tex_path = write_table(
        rows,
        "table_demo",
        out_dir=tmp_path,
        columns=["run_name", "dice", "fps"],
        headers={"run_name": "Method", "dice": "Dice (%)", "fps": "FPS"},
        caption="Segmentation on arcade_val",
        formatters={"dice": lambda r: format_mean_std(r["dice"], r["dice_std"], scale=100)},
    )
    frame = pd.read_csv(csv_path)
    assert list(frame.columns) == ["run_name", "dice", "dice_std", "fps", "dataset"]  # CSV keeps every field
    assert frame["dice"].tolist() == [0.894, 0.92]
    tex = tex_path.read_text()
    rows_tex = assert_wellformed(tex, n_rows=2)
    assert rows_tex[0] == ["Method", r"Dice (\%)", "FPS"]
    assert rows_tex[1] == ["unet", r"89.4 $\pm$ 1.0", "68.200"]
    assert rows_tex[2][0] == r"scarunet-no\_simam"
    assert r"\caption{Segmentation on arcade\_val}" in tex and r"\label{tab:table_demo}" in tex


def test_tabular_cells_rejects_a_ragged_row():
    good = "\\begin{tabular}{lc}\n\\toprule\na & b \\\\\n\\midrule\n1 & 2 \\\\\n\\bottomrule\n\\end{tabular}\n"
    assert tabular_cells(good) == [["a", "b"], ["1", "2"]]
    with pytest.raises(ValueError, match="3 cells for 2 columns"):
        tabular_cells(good.replace("1 & 2", "1 & 2 & 3"))
    with pytest.raises(ValueError, match="not ended"):
        tabular_cells(good.replace("1 & 2 \\\\", "1 & 2"))


def test_write_table_refuses_an_empty_table(tmp_path: Path):
    with pytest.raises(ValueError, match="no rows"):
        write_table([], "empty", out_dir=tmp_path)


@pytest.mark.skipif(shutil.which("pdflatex") is None, reason="pdflatex not installed")
@pytest.mark.integration
def test_latex_compiles(tmp_path: Path):
    rows = [
        rate_row("Shortest path", {"disambiguation": 12, "arrival": 11}, 20),
        rate_row("GAT_reasoning", {"disambiguation": 19, "arrival": 18}, 20),
    ]
    _, tex_path = write_table(rows, "rates", out_dir=tmp_path, columns=["method", "disambiguation", "arrival"])
    doc = tmp_path / "doc.tex"
    doc.write_text(
        "\\documentclass{article}\n\\usepackage{booktabs}\n\\begin{document}\n"
        f"\\input{{{tex_path.name}}}\n\\end{{document}}\n"
    )
    result = subprocess.run(
        ["pdflatex", "-interaction=nonstopmode", "-halt-on-error", doc.name],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=1500,
    )
    assert result.returncode == 0, result.stdout[-2000:]
