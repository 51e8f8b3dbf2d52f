"""The reproduction's plan in parts: steps, estimates, the thesis's settings, the measures."""

from __future__ import annotations

import math

import pytest

from gaitlab.app.reproduction.ablation import FACTORS
from gaitlab.app.reproduction.measure import (
    circular_distance,
    flag_mismatches,
    heading_change,
    phase_distance,
)
from gaitlab.app.reproduction.parts import (
    estimate,
    part_seeds,
    parts,
    resolve_parts,
    steps,
    thesis_differences,
)
from gaitlab.app.reproduction.plan import (
    MAX_JOINT_VELOCITY,
    SCALES,
    _run_config,
    count_evaluations,
    experiments,
)

SMALL = SCALES["small"]
PARTS = [
    "limbs",
    "walks-crab",
    "walks-lizard",
    "long",
    "baselines-crab",
    "baselines-lizard",
    "sync-240",
    "sync-2400",
    "ablation-motors",
    "ablation-posture",
]


def test_the_small_scale_runs_in_these_parts() -> None:
    assert [p.name for p in parts(SMALL)] == PARTS
    assert [p.name for p in parts(SCALES["tiny"])][6:8] == ["sync-8", "sync-16"]
    needs = {p.name: p.needs for p in parts(SMALL)}
    assert needs["baselines-crab"] == ("walks-crab",)
    assert needs["baselines-lizard"] == ("walks-lizard",)
    assert needs["sync-2400"] == ("walks-crab",)
    assert needs["limbs"] == needs["ablation-motors"] == ()


def test_parts_are_chosen_by_name_alias_or_list_in_plan_order() -> None:
    names = lambda chosen: [p.name for p in chosen]  # noqa: E731
    assert names(resolve_parts(SMALL, None)) == PARTS
    assert names(resolve_parts(SMALL, ["sync", "walks-crab"])) == [
        "walks-crab",
        "sync-240",
        "sync-2400",
    ]
    assert names(resolve_parts(SMALL, ["ablation-posture,limbs"])) == ["limbs", "ablation-posture"]
    assert names(resolve_parts(SMALL, ["all"])) == PARTS
    with pytest.raises(ValueError, match="unknown part 'walk'"):
        resolve_parts(SMALL, ["walk"])


def test_steps_repeat_the_walks_the_ablation_baselines_and_sync_over_seeds() -> None:
    by_name = {p.name: p for p in parts(SMALL)}
    seeds = [1, 2, 3, 4, 5]
    assert [s.id for s in steps(SMALL, by_name["limbs"], seeds)] == ["one-leg:s1", "two-legs:s1"]
    walks = steps(SMALL, by_name["walks-crab"], seeds)
    assert len(walks) == 10 and walks[5].id == "crab-walk-no-posture:s1"
    assert len(steps(SMALL, by_name["ablation-motors"], seeds)) == 10
    base = [s.id for s in steps(SMALL, by_name["baselines-lizard"], seeds)]
    assert base[:2] == ["baselines-lizard:reference:s1", "baselines-lizard:reference_open:s1"]
    assert len(base) == 2 + 2 * 5
    sync = steps(SMALL, by_name["sync-2400"], seeds)
    assert len(sync) == 10 and {s.key for s in sync} == {"steady", "generational"}
    # The short sync part runs 10 seeds at least, from the same first seed; more with more.
    short = steps(SMALL, by_name["sync-240"], seeds)
    assert [s.seed for s in short if s.key == "steady"] == list(range(1, 11))
    assert part_seeds(by_name["sync-240"], seeds) == list(range(1, 11))
    assert part_seeds(by_name["sync-240"], list(range(3, 15))) == list(range(3, 15))
    assert part_seeds(by_name["sync-2400"], seeds) == seeds
    assert part_seeds(by_name["walks-crab"], seeds) == seeds
    assert [s.id for s in steps(SMALL, by_name["long"], seeds)] == ["crab-walk-long:s1"]


def test_the_estimate_counts_each_part() -> None:
    plan = estimate(SMALL, 5, episode_seconds=0.5, workers=2)
    crab = count_evaluations(
        _run_config(SMALL, next(e for e in experiments(SMALL) if e.key == "crab-walk"), 1)
    )
    assert plan["parts"]["walks-crab"]["episodes"] == 2 * 5 * crab
    assert plan["parts"]["baselines-crab"]["episodes"] == 2 * 5 * crab + 2
    assert plan["parts"]["sync-240"]["episodes"] == 2 * 10 * 240  # its own 10 seeds
    assert plan["parts"]["sync-2400"]["episodes"] == 2 * 5 * 2400
    assert plan["episodes"] == sum(p["episodes"] for p in plan["parts"].values())
    assert plan["seconds"] == pytest.approx(plan["episodes"] * 0.5 / 2)
    for info in plan["parts"].values():
        assert info["episodes"] == sum(n for _, n in info["rows"])
        assert info["seconds"] <= 2 * 3600  # every part fits a 3-hour session at 0.5 s
    only = estimate(SMALL, 5, episode_seconds=0.5, workers=2, only=["limbs"])
    assert list(only["parts"]) == ["limbs"]


def test_a_runs_evaluation_count_does_not_depend_on_its_seed() -> None:
    exp = next(e for e in experiments(SCALES["tiny"]) if e.key == "crab-walk")
    counts = {count_evaluations(_run_config(SCALES["tiny"], exp, s)) for s in (1, 2, 7)}
    assert len(counts) == 1  # so the estimate may count one seed and multiply


def test_the_settings_that_differ_from_the_thesis() -> None:
    crab = dict(
        (name, (ours, theirs)) for name, ours, theirs in thesis_differences(SMALL, "crab-walk")
    )
    assert crab == {
        "programs.population": ("60", "500"),
        "generations": ("20", "200"),
        "sync.population": ("16", "40"),
        "sync.start_generation": ("2", "20"),
        "sync.offspring": ("8", "30"),
        "sync.random_partners": ("1", "3"),
        "coevolution.relink_every": ("5", "20"),
        "coevolution.relink_candidates": ("2", "5"),
    }
    two = dict((n, (a, b)) for n, a, b in thesis_differences(SMALL, "two-legs"))
    assert two["coevolution.relink_every"] == ("off", "20")
    one = {n for n, _, _ in thesis_differences(SMALL, "one-leg")}
    assert one == {"programs.population", "generations"}  # no EA-s, nothing of its schedule
    long = dict((n, (a, b)) for n, a, b in thesis_differences(SMALL, "crab-walk-long"))
    assert long["generations"] == ("40", "200")
    sync = dict((n, (a, b)) for n, a, b in thesis_differences(SMALL, "", sync_budget=240))
    assert sync == {
        "sync.population": ("16", "40"),
        "sync.offspring": ("16", "30"),
        "max_evaluations": ("240", "2400"),
    }
    assert thesis_differences(SMALL, "", sync_budget=2400) == []  # the thesis's own
    assert thesis_differences(SCALES["paper"], "crab-walk") == []


def test_the_ablation_sets_what_it_says() -> None:
    exps = {e.key: e for e in experiments(SMALL)}
    cap = _run_config(SMALL, exps["crab-walk-no-posture-no-speed-cap"], 1)
    assert cap.robot.max_joint_velocity == MAX_JOINT_VELOCITY == 100.0
    assert cap.task.posture_weight == 0.0
    torso = _run_config(SMALL, exps["crab-walk-no-posture-torso-200"], 1)
    assert torso.robot.torso_motor_force == 200.0 and torso.task.posture_weight == 0.0
    base = _run_config(SMALL, exps["crab-walk-no-posture"], 1)
    assert base.robot.torso_motor_force == 50.0 and base.robot.max_joint_velocity == 10.0
    for factor in FACTORS:
        assert factor.keys[0] == "crab-walk-no-posture"
        assert all(k in exps and exps[k].repeated for k in factor.keys)


def test_heading_change_of_constructed_paths() -> None:
    line = [[t, 0.1 * t, 0.05 * t, 0.1] for t in range(30)]
    assert heading_change(line) == pytest.approx(0.0)
    # A quarter circle, counter-clockwise, in 300 steps: the chords over the first and last
    # 100 steps point 15 and 75 degrees into it, so it turned 60 degrees.
    arc = [[i, math.sin(math.pi / 2 * i / 300), 1 - math.cos(math.pi / 2 * i / 300), 0.1]
           for i in range(301)]  # fmt: skip
    assert heading_change(arc) == pytest.approx(60.0)
    mirrored = [[t, x, -y, z] for t, x, y, z in arc]
    assert heading_change(mirrored) == pytest.approx(-60.0)  # clockwise
    back = [[0, 0, 0, 0], [1, 1, 0, 0], [2, 1.5, 0, 0], [3, 0.5, 0, 0]]
    assert abs(heading_change(back) or 0) == pytest.approx(180.0)  # wrapped to +-180
    still = [[t, 0.0, 0.0, 0.1] for t in range(10)]
    assert heading_change(still) is None
    assert heading_change([[0, 0, 0, 0]]) is None


def test_sync_distances_on_the_circle() -> None:
    assert circular_distance(0.9, 0.1) == pytest.approx(0.2)
    assert circular_distance(0.25, 0.75) == pytest.approx(0.5)
    assert circular_distance(0.3, 0.3) == 0.0
    assert circular_distance(0.0, 1.0) == 0.0
    assert phase_distance([0.0, 0.5, 0.9, 0.25], [0.0, 0.5, 0.1, 0.75]) == pytest.approx(0.7 / 4)
    assert flag_mismatches([True, False, False, True], [True, True, False, False]) == 2
    assert flag_mismatches([False] * 4, [False] * 4) == 0


def test_the_medium_scale_repeats_the_crab_at_five_times_the_generations() -> None:
    medium = SCALES["medium"]
    assert [p.name for p in parts(medium)] == ["walks-crab", "baselines-crab"]
    baselines = next(p for p in parts(medium) if p.kind == "baselines")
    methods = {s.method for s in steps(medium, baselines, [1, 2])}
    assert methods == {"reference", "reference_open", "cma"}
    crab = next(e for e in experiments(medium) if e.key == "crab-walk")
    config = _run_config(medium, crab, 1).evolution
    small = _run_config(SMALL, next(e for e in experiments(SMALL) if e.key == "crab-walk"), 1)
    assert config.generations == 5 * small.evolution.generations
    assert config.programs.population == small.evolution.programs.population
    # The thesis's schedule (5.3.1, 5.3.2): EA-s from generation 20, every 2; relink every 20.
    assert (config.sync.start_generation, config.sync.breed_every) == (20, 2)
    assert config.coevolution.relink_every == 20
    rows = estimate(medium, 5)["parts"]["baselines-crab"]["rows"]
    assert [name for name, _ in rows] == ["crab-walk cma x5", "crab-walk reference"]
