"""``friwalk bench --quick`` checks that the benchmarks run: it fails on a broken benchmark
only; without ``--quick`` a missed target fails."""

from __future__ import annotations

import argparse

import pytest

from friwalk_mj.benchmarks import Result, judged, run_all


@pytest.mark.parametrize(
    ("quick", "figures", "code"),
    [
        (True, [judged("x.ratio", 0.1, "x", ">=", 0.7)], 0),
        (False, [judged("x.ratio", 0.1, "x", ">=", 0.7)], run_all.EXIT_MISSED),
        (True, [Result("x.error", float("nan"), "", "runs", False, "boom")], run_all.EXIT_MISSED),
        (False, [judged("x.ratio", 0.9, "x", ">=", 0.7)], 0),
    ],
)
def test_quick_bench_fails_only_on_a_broken_benchmark(
    monkeypatch: pytest.MonkeyPatch, quick: bool, figures: list[Result], code: int
) -> None:
    monkeypatch.setattr(run_all, "run_benches", lambda names, quick=False: figures)
    args = argparse.Namespace(quick=quick, only="batch", json=None)
    assert run_all.cmd_bench(args) == code


@pytest.mark.parametrize(
    ("argv", "code"), [(["--quick"], 0), ([], 1), (["--bogus"], 2), (["--profile"], 2)]
)
def test_one_benchmark_module_judges_as_the_whole_bench_and_refuses_unknown_options(
    argv: list[str], code: int
) -> None:
    """``python -m friwalk_mj.benchmarks.bench_x``: a missed target fails without --quick
    only; an unknown option (``--profile`` where there is no profile) is refused before
    anything runs."""
    from friwalk_mj.benchmarks import bench_main

    ran: list[bool] = []

    def run(quick: bool = False) -> list[Result]:
        ran.append(quick)
        return [judged("x.ratio", 0.1, "x", ">=", 0.7)]

    try:
        assert bench_main(run, argv) == code
    except SystemExit as exit:
        assert exit.code == code
    assert ran == ([] if code == 2 else ["--quick" in argv])
