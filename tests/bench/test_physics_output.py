"""``auvsim bench``'s output structure (auvsim.bench.physics), from given timings: the bare
step is printed as the floor, a profile part never larger than its whole, each goal only
beside what it governs. No wall-clock assertion."""

from __future__ import annotations

import re

from auvsim.bench.physics import (
    NATIVE_STEP_GOAL,
    PROFILE_TREE,
    floor_of,
    profile_lines,
    run_lines,
    step_lines,
)

US = 1e-6


def _us(line: str) -> float:
    return float(re.search(r"([\d.]+) us", line).group(1))


def _lines(bare_us, native_us, python_us):
    costs = {"bare": bare_us * US, "native": native_us * US, "python": python_us * US}
    return step_lines(costs, integrator="mjINT_RK4", calls=4, steps=100, repeats=3)


def test_the_bare_step_is_printed_as_the_floor_even_when_timed_above_a_callback_step():
    lines = _lines(29.55, 28.99, 479.11)  # the case: bare timed above native
    bare = next(line for line in lines if line.startswith("bare mj_step"))
    steps = [line for line in lines if line.startswith("mj_step +")]
    assert _us(bare) == 28.99 and all(_us(line) >= _us(bare) for line in steps)
    ratios = [float(re.search(r"ratio +([\d.]+)", line).group(1)) for line in steps]
    assert all(r >= 1.0 for r in ratios)
    assert any("29.55" in line and "timing noise" in line for line in lines)  # said, not hidden
    assert "timed in turn" in lines[0]  # how it was measured
    quiet = _lines(7.2, 7.8, 61.0)
    assert _us(quiet[1]) == 7.2 and not any("noise" in line for line in quiet)


def test_the_step_goal_is_printed_only_beside_the_compiled_callback():
    lines = _lines(7.2, 7.8, 61.0)
    with_goal = [line for line in lines if "goal" in line]
    assert len(with_goal) == 1 and "native" in with_goal[0]
    assert f"goal <= {NATIVE_STEP_GOAL:g}" in with_goal[0]
    assert "goal" not in next(line for line in lines if "python" in line)


def test_the_run_lines_floor_and_goal():
    lines = run_lines({"single": 2.246, "hydro": 1.209, "bare": 1.226, "floor": 1.81})
    assert "goal" in lines[0] and not any("goal" in line for line in lines[1:])
    floor = float(re.search(r"\(the floor\) +([\d.]+) s", lines[1]).group(1))
    assert floor == 1.209 and any("1.226" in line and "noise" in line for line in lines)


def _profile(**us):
    names = {"whole": "whole callback", "read": "read state (xmat, qvel)",
             "solver": "solver_wrench_from_state", "hydro": "hydrodynamic_wrench"}  # fmt: skip
    return profile_lines({names[k]: v * US for k, v in us.items()})


def _tree(lines):
    """``{name: (indent, us)}`` of the printed profile lines."""
    out = {}
    for line in lines[1:]:
        m = re.match(r"( +)(.+?) +([-\d.]+) us", line)
        out[m.group(2).strip()] = (len(m.group(1)), float(m.group(3)))
    return out


def test_no_profile_part_is_printed_larger_than_its_whole():
    # timings as the issue saw them: a nested part timed above the whole
    tree = _tree(_profile(whole=40.0, read=4.3, solver=43.4, hydro=18.2))
    for parent, children in PROFILE_TREE.items():
        assert sum(tree[c][1] for c in children) <= tree[parent][1] + 0.02  # 2-decimal rounding
        for c in children:
            assert tree[c][0] > tree[parent][0]  # printed under its parent
    assert all(v >= 0 for _, v in tree.values())  # "the rest" lines included


def test_a_consistent_profile_is_printed_as_timed_with_the_rest():
    lines = _profile(whole=86.46, read=4.31, solver=43.35, hydro=18.15)
    tree = _tree(lines)
    assert tree["whole callback"][1] == 86.46 and tree["solver_wrench_from_state"][1] == 43.35
    assert not any("raised" in line for line in lines)
    assert "100.0 %" in next(line for line in lines if "whole callback" in line)


def test_floor_of_names_the_least_timing():
    assert floor_of({"bare": 1.0, "native": 2.0}) == (1.0, "")
    floor, note = floor_of({"bare": 2.0, "native": 1.5})
    assert floor == 1.5 and "native" in note


def test_the_measured_timings_feed_the_same_lines():
    """A tiny real measurement (20 steps, one round) has the keys the lines read; the floor
    is printed at or below every step, whatever the machine's noise."""
    from auvsim.bench.physics import callback_profile, step_costs

    costs = step_costs(20, 1)
    lines = step_lines(costs, integrator="mjINT_RK4", calls=4, steps=20, repeats=1)
    floor = _us(lines[1])
    assert all(_us(line) >= floor for line in lines if line.startswith("mj_step +"))
    tree = _tree(profile_lines(callback_profile(costs["python_sim"], calls=50, repeats=1)))
    for parent, children in PROFILE_TREE.items():
        assert sum(tree[c][1] for c in children) <= tree[parent][1] + 0.02  # 2-decimal rounding
