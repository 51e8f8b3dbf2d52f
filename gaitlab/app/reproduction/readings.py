"""The settings of each experiment that are the project's reading where the thesis is silent,
as the README says them beside the experiment."""

from __future__ import annotations

from gaitlab.app.reproduction.plan import PAPER, Scale, _run_config, _thesis_config, experiments

__all__ = ["baseline_readings", "experiment_readings", "sync_readings"]

# Said of every experiment whose runs co-evolve EA-s (all but one-leg).
_COEVOLUTION = (
    "a new EA-s individual is tried with the best, the worst and {partners} random EA-f "
    "individual(s) ({paper_partners} at the paper scale; thesis 5.3.3 says only 'several "
    "random'); relinking tries {candidates} candidates ({paper_candidates} at the paper "
    "scale; thesis 5.3.1 names a local search, no number)"
)


def experiment_readings(scale: Scale, key: str, seeds: int) -> list[str]:
    """What in experiment `key`'s settings is the project's, not the thesis's."""
    exp = next(e for e in experiments(scale) if e.key == key)
    config = _run_config(scale, exp, 1)
    e = config.evolution
    walk = config.task.kind == "walk"
    out = (
        []
        if walk
        else [
            f"{config.sim.duration:g} s episodes: the thesis gives 10 s for the walks (thesis "
            "7.2.3.2), none for one-leg and two-legs"
        ]
    )
    out += [
        (
            f"{seeds} seeds: the thesis reports one run per setting (thesis 7.2)"
            if exp.repeated
            else "one seed: the thesis reports one run per setting (thesis 7.2)"
        ),
    ]
    if e.sync.enabled:
        paper_e = _thesis_config(exp).evolution
        out.append(
            _COEVOLUTION.format(
                partners=e.sync.random_partners,
                paper_partners=paper_e.sync.random_partners,
                candidates=e.coevolution.relink_candidates,
                paper_candidates=paper_e.coevolution.relink_candidates,
            )
        )
        paper = PAPER["walk" if walk else "limb"]
        if (e.programs.population, e.generations) != paper:
            out.append(
                "the co-evolution schedule shrunk with EA-f's "
                f"{e.programs.population} x {e.generations} (thesis {paper[0]} x {paper[1]}): "
                f"EA-s from generation {e.sync.start_generation}, {e.sync.offspring} offspring "
                f"every {e.sync.breed_every}, relinking "
                + (f"every {e.coevolution.relink_every}" if e.coevolution.relink_every else "off")
                + "; "
                "the thesis gives its schedule at its own scale only (thesis 5.3.1-5.3.2)"
            )
    if walk and config.task.posture_weight > 0:
        out.append(
            f"posture penalty weight {config.task.posture_weight:g} (the share of the episode "
            "outside the band times the initial distance): the thesis gives the band "
            "(thesis 7.2.3.1), not the penalty's size"
        )
    if config.task.drift_weight > 0:
        out.append(
            f"drift weight {config.task.drift_weight:g} beyond {config.task.drift_tolerance:g} "
            "m off the course: the thesis penalises drift (thesis 7.2.3.2) without a value"
        )
    if walk:
        out.append(
            f"lateral weight {config.task.lateral_weight:g} and jump prevention at "
            f"{config.task.jump_time:g} s: the thesis's 'small constant' and 'small amount "
            "of time' (thesis 7.1.3.1) without values"
        )
    if exp.part.startswith("ablation"):
        out.append("the factors and their levels: the project's (the thesis has no ablation)")
    if key == "crab-walk-long":
        out.append("the longer run's generations: the project's")
    return out


def baseline_readings() -> list[str]:
    """The baselines are the project's: the thesis compares with none."""
    return [
        "the thesis has no baselines: random search, CMA-ES over a sine gait and the "
        "hand-written reference gait are the project's",
        "each baseline run gets the evaluations gaitlab's run of the same seed used (its "
        "cache hits counted), the reference gait one episode",
    ]


def sync_readings(budget: int, population: int, seeds: int) -> list[str]:
    """What in the sync experiment's settings is the project's."""
    own = (
        ""
        if (budget, population) == (2400, 40)
        else f"; {budget} evaluations with {population} individuals is its own smaller budget"
    )
    return [
        f"{budget} evaluations per run: the thesis gives 40 individuals and 'the same number "
        "of evaluations' for both models (thesis 7.2.4), no number; 2400 = 40 x 60 "
        f"generations is the project's reading of it{own}",
        "the fixed program: the first seed's crab-walk champion (the thesis: an individual "
        "of the experiment of thesis 7.1.3.1)",
        f"{seeds} seeds per model: the thesis reports one run per model (thesis 7.2.4)",
    ]
