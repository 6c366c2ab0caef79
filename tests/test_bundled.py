"""Bundled scenarios (guidance_service.sim.bundled): the package data under
guidance_service/scenarios, the top-level ``scenarios`` symlink to it, names and errors."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import pytest

from guidance_service.cli.sim import build_parser
from guidance_service.params import ParamError
from guidance_service.sim import bundled
from guidance_service.sim.scenario import load_scenario

REPO = Path(__file__).resolve().parents[1]
PACKAGED = REPO / "guidance_service" / "scenarios"


def test_the_top_level_scenarios_folder_is_the_packaged_one():
    top = REPO / "scenarios"
    assert top.is_symlink() and top.resolve() == PACKAGED.resolve()


def test_every_set_folder_is_a_bundled_set_with_all_its_files():
    folders = sorted(d.name for d in PACKAGED.iterdir() if d.is_dir() and not d.name.startswith((".", "_")))
    assert bundled.scenario_sets() == tuple(folders)
    assert {"thesis", "challenge"} <= set(folders)
    for name in folders:
        files = sorted(f.name for f in (PACKAGED / name).glob("*.toml"))
        assert bundled.set_members(name) == tuple(f"bundled:{name}/{f}" for f in files)
    assert len(bundled.set_members("thesis")) == 8


def test_a_bundled_name_loads_the_same_scenario_as_its_file():
    by_name = load_scenario("bundled:thesis/02_head_on.toml")
    by_file = load_scenario(PACKAGED / "thesis" / "02_head_on.toml")
    assert by_name.source == "bundled:thesis/02_head_on.toml"
    assert dataclasses.replace(by_name, source=by_file.source) == by_file
    assert bundled.bundled_path("thesis/02_head_on.toml") == PACKAGED / "thesis" / "02_head_on.toml"


@pytest.mark.parametrize(
    ("name", "words"),
    [
        ("bundled:nope/02_head_on.toml", "no bundled scenario set 'nope'; known: challenge"),
        ("bundled:thesis/nope.toml", "thesis has: 01_overtaking.toml"),
        ("bundled:thesis", "expected bundled:SET/NAME.toml"),
        ("bundled:thesis/../../pyproject.toml", "expected bundled:SET/NAME.toml"),
    ],
)
def test_a_bad_bundled_name_is_a_param_error_naming_what_exists(name, words):
    with pytest.raises(ParamError) as err:
        load_scenario(name)
    assert words in str(err.value) and name in str(err.value)


def _run_args(*argv: str) -> argparse.Namespace:
    return build_parser().parse_args(["run", *argv])


def test_guidance_sim_run_set_adds_the_bundled_set_after_the_files(monkeypatch):
    from guidance_service.cli import run as run_cli

    last = bundled.set_members("thesis")[-1]
    seen: list[str] = []

    def fake_load(f):  # stop at the last name: the runs are other tests'
        seen.append(str(f))
        if f == last:
            raise ParamError("stop", "here")

    monkeypatch.setattr("guidance_service.sim.scenario.load_scenario", fake_load)
    with pytest.raises(SystemExit):
        run_cli.cmd_run(_run_args("extra.toml", "--set", "challenge", "--set", "thesis"))
    assert seen == ["extra.toml", *bundled.set_members("challenge"), *bundled.set_members("thesis")]


@pytest.mark.parametrize(
    ("argv", "words"), [(["--set", "nope"], "no bundled scenario set 'nope'"), ([], "give scenario files")]
)
def test_guidance_sim_run_without_scenarios_or_with_an_unknown_set_is_a_usage_error(argv, words, capsys):
    from guidance_service.cli import run as run_cli

    with pytest.raises(SystemExit) as exit_:
        run_cli.cmd_run(_run_args(*argv))
    assert exit_.value.code == 2 and words in capsys.readouterr().err
