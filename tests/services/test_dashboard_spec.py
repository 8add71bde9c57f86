"""The dashboard on spec studies (scenario "spec"): theta's names and box from the stored
spec, the spec's fixed points and bench in the scene, parallel coordinates for a theta of
more than three coordinates (scaled to theta's box, hand-computed below), and, in headless
Chromium on a real database, a 6-parameter study's parallel coordinates (one line per
evaluation, no theta box) and a 3-parameter study's box.
"""

from __future__ import annotations

import copy
import re
import socket
import time
from html import unescape
from pathlib import Path

import numpy as np
import pytest

from core.scenarios import make_scenario
from core.scenarios.export import builtin_spec
from core.scenarios.standing import SUPPORT_FORCE
from services.dashboard.charts import Line, axis_xs, parallel_coordinates
from services.dashboard.colors import FAILED, cost_color
from services.dashboard.reader import Reader
from services.dashboard.robot import locked_positions
from services.dashboard.series import unit_scaled
from services.dashboard.session import support_force
from services.dashboard.specs import (
    free_parameters,
    spec_bounds,
    spec_marks,
    theta_names,
    uses_theta,
)
from services.dashboard.study_panel import parallel_lines, theta_chart, theta_table
from services.dashboard.study_scene import theta_points
from services.dashboard.views import RolloutRow, StudyView
from services.store.db import session_scope
from services.store.migrate import upgrade
from services.store.replay import encode
from services.store.rollouts import RolloutResult, add_candidates, claim, record
from services.store.studies import create_study
from tests.browser import CHROMIUM_ARGS, chromium

ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts"  # gitignored screenshots
TARGET = (0.36, -0.23, 0.50)
SIX_NAME, THREE_NAME = "spec six parameters", "spec three parameters"
SIX_NAMES = tuple(f"{p}[{k}]" for p in ("com_middle", "com_goal") for k in range(3))


def six_parameter_spec() -> dict:
    """Reaching's spec with a free CoM waypoint before the free CoM goal: theta has 6."""
    spec = builtin_spec("reaching", target=TARGET)
    spec["name"] = "reaching through a free CoM middle"
    spec["tasks"][0]["trajectory"]["waypoints"] = ["com_middle", "com_goal"]
    goal = spec["parameters"]["com_goal"]
    spec["parameters"] = {"com_middle": copy.deepcopy(goal), **spec["parameters"]}
    return spec


def study_view(spec: dict | None, rollouts=(), lower=None, upper=None, **kw) -> StudyView:
    fields = dict(id=1, name="s", scenario="spec" if spec else "reaching", solver="bo",
                  state="running", reason=None, params={"spec": spec} if spec else {},
                  lower=lower, upper=upper, theta0=None, budget=8, best_index=None, case=None,
                  sweep_id=None, rollouts=tuple(rollouts))  # fmt: skip
    return StudyView(**(fields | kw))


def rollout(index: int, theta, state: str = "done", rel: float | None = 1.0) -> RolloutRow:
    return RolloutRow(id=index + 1, index=index, state=state, theta=tuple(theta),
                      relative={"total": rel})  # fmt: skip


# theta's names and box ---------------------------------------------------------------------
HAND_SPEC = {"parameters": {
    "a": {"original": [0.1], "lower": [0.0], "upper": [1.0]},
    "fixed": {"value": [1.0, 2.0, 3.0]},
    "p": {"original": [0.0, 0.0, 0.0], "lower": [-1.0, -2.0, -3.0], "upper": [1.0, 2.0, 3.0]},
}}  # fmt: skip


def test_theta_names_and_box_are_the_free_parameters_in_declaration_order():
    assert theta_names(HAND_SPEC) == ("a", "p[0]", "p[1]", "p[2]")
    assert spec_bounds(HAND_SPEC) == ((0.0, -1.0, -2.0, -3.0), (1.0, 1.0, 2.0, 3.0))
    assert theta_names(six_parameter_spec()) == SIX_NAMES


def test_a_study_takes_its_box_from_its_row_else_from_its_spec():
    study = study_view(HAND_SPEC)
    assert study.spec is HAND_SPEC and study.theta_size == 4
    assert study.bounds == spec_bounds(HAND_SPEC)
    assert study.theta_names == ("a", "p[0]", "p[1]", "p[2]")
    started = study_view(HAND_SPEC, lower=(0.0,) * 4, upper=(0.5,) * 4)
    assert started.bounds == ((0.0,) * 4, (0.5,) * 4)
    builtin = study_view(None, lower=(0, 0, 0), upper=(1, 1, 1))
    assert builtin.spec is None and builtin.theta_size == 3
    assert builtin.theta_names == ("x", "y", "z")
    # A "spec" param on another scenario is not a spec study.
    assert study_view(None, params={"spec": HAND_SPEC}).spec is None


def test_only_a_theta_that_is_one_point_is_drawn_as_a_point():
    """Three scalars on different waypoints are no point in space: parallel coordinates."""
    three_scalars = {"parameters": {k: {"original": [0.0], "lower": [-1.0], "upper": [1.0]}
                                    for k in "abc"}}
    assert study_view(three_scalars).theta_size == 3
    assert not study_view(three_scalars).theta_is_point
    assert study_view(builtin_spec("reaching", target=TARGET)).theta_is_point
    assert study_view(None, lower=(0, 0, 0), upper=(1, 1, 1)).theta_is_point
    assert not study_view(six_parameter_spec()).theta_is_point


def test_a_waypoint_moves_with_theta_when_it_names_a_free_parameter():
    free = {"p", "a"}
    assert uses_theta("p", free) and uses_theta([0.1, "start", "p[2]"], free)
    assert uses_theta(["a", 0.0, 0.0], free)
    assert not uses_theta("fixed", free)
    assert not uses_theta(["start+0.15", 0.2, "fixed[1]"], free)


# Parallel coordinates ----------------------------------------------------------------------
def test_unit_scaling_puts_lower_at_0_and_upper_at_1():
    out = unit_scaled([(1.0, 0.0, 7.0), (2.0, -1.0, 7.0), (3.0, 5.0, 7.0)],
                      (0.0, -1.0, 7.0), (2.0, 1.0, 7.0))  # fmt: skip
    np.testing.assert_allclose(out, [[0.5, 0.5, 0.5], [1.0, 0.0, 0.5], [1.0, 1.0, 0.5]])
    assert unit_scaled([], (0.0, 0.0), (1.0, 1.0)).shape == (0, 2)


def test_axes_are_evenly_spaced_between_the_margins():
    np.testing.assert_allclose(axis_xs(4), [30.0, 130.0, 230.0, 330.0])  # (360 - 2 * 30) / 3
    np.testing.assert_allclose(axis_xs(1), [180.0])


def test_twelve_axes_stagger_their_tick_labels_and_start_lower():
    """More than six axes (25 px apart for twelve): odd axes' bound labels 10 px lower, the
    axes from y 44 to 194."""
    names = [f"p{k}" for k in range(12)]
    svg = parallel_coordinates(names, [0.0] * 12, [1.0] * 12, [Line([1.0] * 12, (0, 0, 0),
                                                                    "#0")], title="t")
    assert polylines(svg)[0][1][0] == (30.0, 44.0)
    ys = [float(y) for y in re.findall(r'y="([0-9.]+)" text-anchor="middle"', svg)]
    assert ys[:4] == [28.0, 206.0, 38.0, 216.0]  # axis 0: upper, lower; axis 1: both lower


def polylines(svg: str, kind: str = "evaluation") -> list[tuple[str, list[tuple[float, float]]]]:
    """(class, points) of the chart's polylines whose class starts with `kind`."""
    out = []
    for cls, points in re.findall(r'<polyline class="([^"]*)" points="([^"]*)"', svg):
        if cls.split()[0] == kind:
            out.append((cls, [tuple(map(float, p.split(","))) for p in points.split()]))
    return out


def test_parallel_coordinates_draw_one_scaled_polyline_per_line():
    """Two axes at x 30 and 330, from y 184 (lower) to 34 (upper): theta (0.5, 2) in the box
    [0, 1] x [0, 2] is at (30, 109) and (330, 34); (1, 0) at (30, 34) and (330, 184)."""
    lines = [Line((0.5, 2.0), (1, 2, 3), "#1 · 0.5"), Line((1.0, 0.0), (4, 5, 6), "#2", True),
             Line((0.0, 1.0), (7, 8, 9), "#3 <failed>")]
    svg = parallel_coordinates(["a", "b[0]"], (0.0, 0.0), (1.0, 2.0), lines, title="theta")
    drawn = polylines(svg)
    assert [cls for cls, _ in drawn] == ["evaluation", "evaluation", "evaluation selected"]
    assert drawn[0][1] == [(30.0, 109.0), (330.0, 34.0)]
    assert drawn[1][1] == [(30.0, 184.0), (330.0, 109.0)]
    assert drawn[2][1] == [(30.0, 34.0), (330.0, 184.0)]  # the highlighted one, drawn last
    assert polylines(svg, "halo")[0][1] == drawn[2][1]
    assert 'stroke="rgb(4,5,6)" stroke-width="3"' in svg
    names = re.findall(r'class="axis-name"[^>]*>([^<]*)<', svg)
    assert names == ["a", "b[0]"] and svg.count('class="axis"') == 2
    assert "&lt;failed&gt;" in svg
    ticks = [unescape(t) for t in re.findall(r'font-size:9px;fill:#444">([^<]*)<', svg)]
    assert ticks == ["1", "0", "2", "0"]  # upper above, lower below each axis


def test_a_study_draws_each_finished_evaluation_coloured_by_cost():
    spec = six_parameter_spec()
    lower, upper = spec_bounds(spec)
    mid = tuple((lo + hi) / 2 for lo, hi in zip(lower, upper, strict=True))
    rows = [rollout(0, mid), rollout(1, lower, rel=0.5), rollout(2, upper, "failed", None),
            rollout(3, mid, "running", None)]
    study = study_view(spec, rows)
    lines = parallel_lines(study, selected=1)
    assert [line.label for line in lines] == ["#0 · 1.000", "#1 · 0.500", "#2 · failed"]
    assert [line.color for line in lines] == [cost_color(1.0), cost_color(0.5), FAILED]
    assert [line.highlighted for line in lines] == [False, True, False]
    svg = theta_chart(study, selected=1)
    drawn = polylines(svg)
    assert len(drawn) == 3 and "theta (6 coordinates)" in svg
    assert re.findall(r'class="axis-name"[^>]*>([^<]*)<', svg) == list(SIX_NAMES)
    top, bottom = 34, 184  # six axes, 60 px apart: tick labels in one row
    assert [y for _, y in drawn[0][1]] == [pytest.approx((top + bottom) / 2)] * 6
    assert [y for _, y in drawn[1][1]] == [pytest.approx(top)] * 6  # failed: at the uppers
    assert [y for _, y in drawn[2][1]] == [pytest.approx(bottom)] * 6  # selected, last
    for name in SIX_NAMES:
        assert f">{name}<" in theta_table(study, 1)
    assert theta_points(study)[0].shape == (0, 3)  # nothing for the 3-D cloud


# The spec's fixed points -------------------------------------------------------------------
def test_reaching_spec_marks_its_target_as_the_finish_and_not_the_free_com_goal():
    for spec in (builtin_spec("reaching", target=TARGET), six_parameter_spec()):
        marks = spec_marks(spec)
        assert marks.problem is None and marks.bench is None
        (mark,) = marks.marks  # the CoM's waypoints move with theta
        assert mark.task == "r_hand" and mark.label == "r_hand goal · finish"
        assert mark.position == pytest.approx(TARGET) and mark.radius == 0.03


def test_fixed_waypoints_resolve_start_from_the_initial_posture():
    """A hand waypoint at the hand's start height, and the seated CoM goal (0, start,
    start + 0.15) of sit-to-stand; the bench of the seated set-up."""
    spec = builtin_spec("reaching", target=TARGET)
    spec["tasks"][1]["trajectory"]["waypoints"] = [[0.3, -0.2, "start"], "target"]
    scenario = make_scenario("spec", spec=spec)
    hand_start = scenario.trajectories(scenario.theta0, scenario.setup)["r_hand"].start
    marks = spec_marks(spec).marks
    assert [m.label for m in marks] == ["r_hand waypoint 1", "r_hand goal · finish"]
    assert marks[0].position == pytest.approx((0.3, -0.2, hand_start[2]))
    assert marks[0].radius is None

    standing = builtin_spec("standing")
    scenario = make_scenario("spec", spec=standing)
    com_start = scenario.trajectories(scenario.theta0, scenario.setup)["com"].start
    marks = spec_marks(standing)
    (mark,) = marks.marks
    assert mark.label == "com goal · finish" and mark.radius == 0.03
    assert mark.position == pytest.approx((0.0, com_start[1], com_start[2] + 0.15))
    x, top, size = marks.bench
    assert (x, top) == pytest.approx((scenario.bench.x, scenario.bench.top))
    assert size == scenario.bench.size


def test_a_spec_core_refuses_draws_no_points():
    spec = builtin_spec("reaching", target=TARGET)
    spec["tasks"][1]["frame"] = "no_such_link"
    marks = spec_marks(spec)
    assert marks.marks == () and "no_such_link" in marks.problem


def test_spec_replays_lock_the_joints_of_the_spec_and_draw_its_forearm_support():
    spec = builtin_spec("standing", support=True)
    spec["robot"]["locked"] = {"l_elbow": 0.3}
    locked = locked_positions("spec", spec)
    assert locked["l_elbow"] == 0.3 and locked["r_wrist_yaw"] == 0.0
    assert locked_positions("spec", builtin_spec("reaching"))["r_wrist_yaw"] == 0.698
    np.testing.assert_allclose(support_force(study_view(spec)), SUPPORT_FORCE)
    assert support_force(study_view(builtin_spec("standing"))) is None


# Stored studies ----------------------------------------------------------------------------
def store_spec_study(url: str, name: str, spec: dict, relatives: list[float | None],
                     replay: bytes | None = None) -> int:  # fmt: skip
    """A spec study with a finished rollout per relative cost (None: failed) and one queued,
    written with the store's functions as a worker would (its box fixed on the row)."""
    lower, upper = (np.array(v) for v in spec_bounds(spec))
    theta0 = [v for _, p in free_parameters(spec) for v in p["original"]]
    rng = np.random.default_rng(len(relatives))
    with session_scope(url, write=True) as session:
        study = create_study(session, name=name, scenario="spec", params={"spec": spec},
                             solver="bo", solver_options={}, seed=0, budget=10,
                             lower=lower.tolist(), upper=upper.tolist(),
                             theta0=theta0)  # fmt: skip
        thetas = [theta0] + [rng.uniform(lower, upper).tolist() for _ in relatives]
        ids = add_candidates(session, study, list(enumerate(thetas)))
        for rollout_id, rel in zip(ids, relatives, strict=False):  # the last: queued
            row = claim(session, rollout_id, "test")
            if rel is None:
                record(session, row, RolloutResult(failed=True, error="fell"), None)
                continue
            cost = {"tracking": {"com": rel}, "goal": {"com": rel}, "energy": rel,
                    "t_end": 1.0, "j_c": 3.0 * rel}  # fmt: skip
            record(session, row, RolloutResult(failed=False, cost=cost, replay=replay),
                   dict.fromkeys(("total", "tracking", "goal", "energy"), rel))  # fmt: skip
        study.state, study.best_index = "running", 1
        return study.id


def test_the_reader_keeps_a_spec_studys_spec(db_url):
    spec = six_parameter_spec()
    study_id = store_spec_study(db_url, SIX_NAME, spec, [1.0, 0.7, None])
    study = Reader(db_url).study(study_id)
    assert study.spec == spec and study.theta_size == 6 and study.theta_names == SIX_NAMES
    assert [r.state for r in study.rollouts] == ["done", "done", "failed", "queued"]
    assert len(parallel_lines(study, None)) == 3


# In a browser ------------------------------------------------------------------------------
def still_replay(n: int = 10) -> bytes:
    """A replay of the robot standing still (base 0.6 m up), the first frame a tab shows."""
    t = np.arange(n) * 0.04
    q = np.zeros((n, 7))
    q[:, 2], q[:, 6] = 0.6, 1.0
    return encode({"t": t, "q": q, "joint_names": [], "events": {}})


SIX_RELATIVES = [1.0, 0.6, 1.4, None, 2.5]  # the original, three more, a failure
THREE_RELATIVES = [1.0, 0.8, 1.2]


@pytest.fixture(scope="module")
def spec_database(tmp_path_factory):
    url = f"sqlite:///{tmp_path_factory.mktemp('dashboard_spec') / 'tcopt.db'}"
    upgrade(url)
    replay = still_replay()
    three = store_spec_study(url, THREE_NAME, builtin_spec("reaching", target=TARGET),
                             THREE_RELATIVES, replay)  # fmt: skip
    six = store_spec_study(url, SIX_NAME, six_parameter_spec(), SIX_RELATIVES, replay)
    return url, six, three  # the six-parameter study is the newest: a tab opens it first


@pytest.fixture(scope="module")
def dashboard(spec_database):
    from services.dashboard.app import Dashboard

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    app = Dashboard(spec_database[0], port=port, poll_s=0.5)
    app.start()
    try:
        yield app
    finally:
        app.stop()


@pytest.fixture(scope="module")
def page(dashboard):
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=chromium(), args=CHROMIUM_ARGS)
        tab = browser.new_page(viewport={"width": 1280, "height": 1000})
        errors: list[str] = []
        tab.on("pageerror", lambda error: errors.append(str(error)))
        tab.goto(f"http://127.0.0.1:{dashboard.port}", wait_until="domcontentloaded")
        yield tab
        browser.close()
        assert not errors, errors


def session_showing(dashboard, study_id: int, nodes: tuple[str, ...] = (),
                    timeout_s: float = 60.0):  # fmt: skip
    """The (only) tab's session once it shows `study_id` with its overlays drawn (all of
    `nodes`, if named: the scene fills in as the study's rows load)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        sessions = list(dashboard.sessions.values())
        if sessions and sessions[0].study is not None and sessions[0].study.id == study_id:
            drawn = sessions[0].study_scene._nodes
            if drawn and all(name in drawn for name in nodes):
                return sessions[0]
        time.sleep(0.2)
    raise AssertionError(f"the tab did not show study {study_id} with {nodes} drawn")


def test_a_six_parameter_study_shows_parallel_coordinates_and_no_box(page, dashboard,
                                                                     spec_database):  # fmt: skip
    _, six, _ = spec_database
    page.wait_for_selector("text=theta (6 coordinates)", timeout=90_000)
    chart = page.locator("svg.parallel-coordinates")
    assert chart.count() == 1 and chart.is_visible()
    finished = len(SIX_RELATIVES)
    assert chart.locator("polyline.evaluation").count() == finished  # the queued one: none
    assert chart.locator("polyline.selected").count() == 1  # the best, #1, by default
    assert chart.locator("text.axis-name").all_text_contents() == list(SIX_NAMES)
    box = chart.bounding_box()
    assert box["width"] > 200 and box["height"] > 150, box
    nodes = session_showing(dashboard, six).study_scene._nodes
    assert not {"box", "thetas", "selected"} & set(nodes)
    assert {"mark0", "mark0_label"} <= set(nodes)  # the reach target, the finish
    page.wait_for_selector("text=first frame of #1", timeout=60_000)
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=ARTIFACTS / "dashboard_spec_six.png")


def test_a_three_parameter_study_shows_its_box_and_thetas(page, dashboard, spec_database):
    _, six, three = spec_database
    session_showing(dashboard, six)
    page.get_by_label("Open", exact=True).first.click()
    page.get_by_role("option", name=re.compile(THREE_NAME)).first.click()
    session = session_showing(dashboard, three, nodes=("box", "thetas", "selected", "mark0"))
    nodes = session.study_scene._nodes
    lower, upper = (np.array(v) for v in spec_bounds(builtin_spec("reaching", target=TARGET)))
    np.testing.assert_allclose(nodes["box"].dimensions, upper - lower, atol=1e-6)
    np.testing.assert_allclose(nodes["box"].position, (lower + upper) / 2, atol=1e-6)
    assert len(nodes["thetas"].points) == len(THREE_RELATIVES)
    page.get_by_text("com_goal[2]", exact=True).first.wait_for(timeout=30_000)  # the table
    # the six-parameter study's chart goes once the browser has applied the switch
    page.locator("svg.parallel-coordinates").first.wait_for(state="hidden", timeout=30_000)
    page.wait_for_selector("text=first frame of #1", timeout=60_000)
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=ARTIFACTS / "dashboard_spec_three.png")
