"""Surveys with every turn-around refined by the OCP (``refine_turns``), as jobs.

Through a real ``auvplan serve`` (uvicorn, the embedded engine's solver process): four
lanes of 20 m, 30 m apart, REMUS 100 with surge and rudder.  The job is crashed while it
runs and finished by the next server on the same store; its result is checked against
independent truths: the turns' ends from the lane geometry, each refined turn flown by
the oracle's own closed loop (Kirchhoff's equations, DOP853, the client's law from the
returned samples and gains) to its goal, and the two congruent turns solved once (the
second the first moved by 60 m east).  Then the mission file of the finished job, a
failing refinement path, and the 422s of bad options (in-process).
"""

from __future__ import annotations

import copy
import json
import math
import os
import signal
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest
from fastapi.testclient import TestClient

from models.actuators import torpedo_inputs
from models.se3 import euler_zyx_to_rotation, se3_distance, se3_from_parts
from models.trajectory import Trajectory
from models.vehicle import remus100_paper
from service import tasks
from tests.oracles import fly_closed_loop
from tests.service.live import LiveServer
from tests.service.test_end_to_end import child_processes, wait_state
from tracking.lqr import TrackingController, TrackingWeights

SPACING_M = 30.0
LENGTH_M = 20.0
DEPTH_M = 10.0
MAX_CONTROLS = [20.0, 10.0]


def survey_body(lanes: int = 4, **refine: Any) -> dict[str, Any]:
    return {
        "vehicle": "remus100-paper",
        "actuators": {"preset": "torpedo-surge-rudder", "max_controls": MAX_CONTROLS},
        "fluid": "viscous",
        "area": {
            "origin_ned": [0.0, 0.0, DEPTH_M],
            "heading_deg": 0.0,
            "length_m": LENGTH_M,
            "width_m": SPACING_M * (lanes - 1),
            "lane_spacing_m": SPACING_M,
        },
        "limits": {"max_speed_mps": 2.0, "max_angular_rate_radps": 0.5},
        "tracking": {"include_gains": True},
        "refine_turns": {"intervals": 40, **refine},
    }


def turn_ends(k: int) -> tuple[np.ndarray, np.ndarray]:
    """From the lane geometry alone: turn ``k`` runs from the end of lane ``k`` to the
    start of lane ``k + 1``; even lanes head north from ``(0, 30 k)``, odd lanes head
    south from ``(20, 30 k)``; all at rest, 10 m deep."""

    def pose(north: float, lane: int, yaw: float) -> np.ndarray:
        return se3_from_parts(
            euler_zyx_to_rotation(0.0, 0.0, yaw), [north, SPACING_M * lane, DEPTH_M]
        )

    end = pose(LENGTH_M, k, 0.0) if k % 2 == 0 else pose(0.0, k, math.pi)
    start = pose(LENGTH_M, k + 1, math.pi) if k % 2 == 0 else pose(0.0, k + 1, 0.0)
    return end, start


def controller_from_json(samples: dict[str, Any], tracking: dict[str, Any]) -> TrackingController:
    """The law a client flies, from the response alone (samples and gains)."""
    t = np.asarray(samples["t_s"], dtype=float)
    reference = Trajectory(
        t_s=t,
        position=np.asarray(samples["position"], dtype=float),
        quaternion=np.asarray(samples["quaternion"], dtype=float),
        velocity=np.asarray(samples["velocity"], dtype=float),
        controls=np.asarray(samples["controls"], dtype=float),
    )
    bounds = [math.inf if b is None else b for b in tracking["max_controls"]]
    return TrackingController(
        reference=reference,
        t_s=np.asarray(tracking["t_s"], dtype=float),
        gains=np.asarray(tracking["gains"], dtype=float),
        max_controls=np.asarray(bounds, dtype=float),
        weights=TrackingWeights(),
        control_scale=np.asarray(tracking["control_scale"], dtype=float),
        hold_controls=np.asarray(tracking["hold_controls"], dtype=float),
    )


@pytest.fixture(scope="module")
def finished_job(tmp_path_factory: pytest.TempPathFactory) -> Any:
    """The refined survey submitted, the server crashed while the job runs, the job
    finished by the next server on the same store (which then serves the tests)."""
    db = tmp_path_factory.mktemp("refined-survey") / "jobs.sqlite3"
    server = LiveServer(db, workers=1, env={"AUVPLAN_PLAN_WORKERS": "1"}).start()
    try:
        # the uncertainty box at the nominal model: with the default box no kinematic turn
        # of this survey holds (surge and rudder bounded by 20 N and 10 N), the planner
        # answers the turn of the largest margin (in reverse), and its refinement, warm
        # started from it, ended 0.03 m off nominally (measured, 2026-12-22); this job
        # tests the job machinery and the refinement's closed loop, as before the box
        body = survey_body()
        body["tracking"]["uncertainty"] = {"drag_scale": [1.0, 1.0], "inertia_scale": [1.0, 1.0]}
        created = httpx.post(f"{server.url}/v1/missions/survey", json=body, timeout=60)
        assert created.status_code == 202, created.text
        location = created.headers["location"]
        running = wait_state(server.url + location, {"running"}, 60, block_s=0)
        assert running["state"] == "running"
        # freeze the solver processes so that the job cannot end before the crash
        assert server.process is not None
        for child in child_processes(server.process.pid):
            os.kill(child, signal.SIGSTOP)
    finally:
        server.stop(kill=True)
    again = LiveServer(db, workers=1, env={"AUVPLAN_PLAN_WORKERS": "1"}).start()
    try:
        job = wait_state(again.url + location, {"succeeded", "failed"}, timeout_s=300)
        yield again, created, job
    finally:
        again.stop()


def test_the_job_is_acknowledged_survives_a_crash_and_succeeds(finished_job: Any) -> None:
    server, created, job = finished_job
    first = created.json()
    assert created.headers["location"] == f"/v1/missions/survey/jobs/{first['id']}"
    assert first["links"]["self"] == created.headers["location"]
    assert first["kind"] == "refined_survey"
    assert job["state"] == "succeeded", job["error"]
    assert job["attempts"] == 2  # run again by the second server after the crash
    # the progress the task reported, turn by turn: the last report stays
    assert job["progress"] == {"done": 3, "total": 3, "unit": "turn-arounds"}
    result = job["result"]
    assert result["refinement"]["status"] == "refined"
    assert result["refinement"]["turns"] == 3
    assert result["refinement"]["refined_legs"] == [1, 3, 5]
    assert result["needs_refinement"] == [] and result["exact"] is True
    listed = httpx.get(f"{server.url}/v1/missions/survey/jobs", timeout=10).json()
    assert [j["id"] for j in listed] == [first["id"]]


def test_each_refined_turn_is_flown_to_its_goal_by_an_independent_simulation(
    finished_job: Any,
) -> None:
    _, _, job = finished_job
    legs = job["result"]["legs"]
    vehicle = remus100_paper()
    fields = torpedo_inputs(vehicle, "torpedo-surge-rudder", max_controls=MAX_CONTROLS).fields
    for k in range(3):
        leg = legs[2 * k + 1]
        assert leg["kind"] == "turn" and leg["status"] == "refined", leg["note"]
        assert leg["segments"] == [] and not leg["needs_refinement"]
        start, goal = turn_ends(k)
        samples = leg["samples"]
        assert np.allclose(samples["position"][0], start[:3, 3], atol=1e-6)
        assert np.allclose(samples["position"][-1], goal[:3, 3], atol=1e-4)
        assert leg["duration_s"] == pytest.approx(samples["t_s"][-1], rel=1e-9)
        assert leg["verification"]["closed_loop"]["flown"] is True
    # Flown by the oracle: turn 3 (its own solve) and turn 5 (turn 1's solve, moved: its
    # flight from its own start checks the reuse too; turn 1 is the same flight 60 m
    # west).  About 8 s each: the oracle restarts DOP853 at every sample.
    for k in (1, 2):
        leg = legs[2 * k + 1]
        start, goal = turn_ends(k)
        closed = leg["verification"]["closed_loop"]
        controller = controller_from_json(leg["samples"], leg["tracking"])
        final, xi = fly_closed_loop(
            vehicle.metric, vehicle.drag, fields, controller, start, rtol=1e-7
        )
        dp, da = se3_distance(final, goal)
        # within the request's tracking tolerance (defaults 0.01 m, 0.1 deg): measured
        # 2.5e-4 m (turn 3) and 3.0e-5 m (turn 5)
        assert dp < closed["goal_tolerance_m"] and da < closed["goal_tolerance_rad"]
        nominal = closed["cases"][0]
        assert nominal["name"] == "nominal"
        # and where the service's CVODES flight says (measured within 3e-7 m)
        assert abs(dp - nominal["final_position_error_m"]) < 5e-6
        assert np.linalg.norm(xi) < 1e-2  # at rest (measured 1.9e-4)


def test_congruent_turns_are_solved_once(finished_job: Any) -> None:
    _, _, job = finished_job
    result = job["result"]
    legs = result["legs"]
    # turns 1 and 5 are the same turn 60 m apart; turn 3 is their mirror image
    assert result["refinement"]["solves"] == 2
    assert legs[1]["refinement"]["solved_for"] is None
    assert legs[3]["refinement"]["solved_for"] is None
    assert legs[5]["refinement"]["solved_for"] == 1
    assert legs[5]["refinement"]["solve_time_s"] == 0.0
    first, moved = legs[1]["samples"], legs[5]["samples"]
    shift = np.array([0.0, 2 * SPACING_M, 0.0])
    assert np.allclose(np.asarray(moved["position"]), np.asarray(first["position"]) + shift)
    assert np.allclose(moved["quaternion"], first["quaternion"])
    assert moved["controls"] == first["controls"]
    assert legs[5]["tracking"]["gains"] == legs[1]["tracking"]["gains"]
    # the mission's clock counts the refined turns
    t = 0.0
    for leg in legs:
        assert leg["t_start_s"] == pytest.approx(t, abs=1e-9)
        t += leg["duration_s"]
    assert result["total_duration_s"] == pytest.approx(t)


def test_the_finished_job_exports_its_mission_with_the_refined_turns(finished_job: Any) -> None:
    server, created, job = finished_job
    url = server.url + created.headers["location"] + "/path.geojson"
    params = {"latitude_deg": 41.5, "longitude_deg": -70.6, "waypoint_spacing_m": 2.0}
    refined = httpx.get(url, params=params, timeout=120)
    assert refined.status_code == 200, refined.text
    body = survey_body()
    body.pop("refine_turns")
    kinematic = httpx.post(
        f"{server.url}/v1/exports/surveys/path.geojson", json=body, params=params, timeout=120
    )
    assert kinematic.status_code == 200, kinematic.text

    def northmost(text: str) -> float:
        """The largest latitude of the path's line (deg)."""
        lines = [f for f in json.loads(text)["features"] if f["geometry"]["type"] == "LineString"]
        return max(c[1] for f in lines for c in f["geometry"]["coordinates"])

    # the path reaches as far north as the refined turns do (their samples in the job's
    # result), not as far as the kinematic turns: waypoints every 2 m along a turn of
    # radius about 15 m cut its apex by at most 2^2 / (2 * 15) = 0.13 m
    top = max(
        p[0]
        for leg in job["result"]["legs"]
        if leg["kind"] == "turn"
        for p in leg["samples"]["position"]
    )
    phi = math.radians(41.5)  # metres per degree of latitude on WGS 84 there (to 1e-5)
    per_deg = 111_132.954 - 559.822 * math.cos(2 * phi) + 1.175 * math.cos(4 * phi)
    assert (northmost(refined.text) - 41.5) * per_deg == pytest.approx(top, abs=0.3)
    assert abs(northmost(refined.text) - northmost(kinematic.text)) * per_deg > 0.5
    # the waypoint exports of a POST with refine_turns point at the job instead
    r = httpx.post(
        f"{server.url}/v1/exports/surveys/path.geojson",
        json=survey_body(),
        params=params,
        timeout=30,
    )
    assert r.status_code == 422 and r.json()["field"] == "body.refine_turns"
    # a finished job cannot be cancelled
    assert httpx.delete(server.url + created.headers["location"], timeout=10).status_code == 409


# -- in-process: a failing refinement path, bad options ---------------------------------


@pytest.fixture(scope="module")
def app_client(tmp_path_factory: pytest.TempPathFactory) -> Any:
    from service.app import create_app
    from service.settings import Settings

    settings = Settings(
        db_path=tmp_path_factory.mktemp("refined-survey-app") / "jobs.sqlite3",
        workers=1,
        plan_workers=0,
        job_time_limit_s=120.0,
        max_intervals=100,
    )
    with TestClient(create_app(settings), raise_server_exceptions=False) as client:
        yield client


def test_a_failing_refinement_is_reported_with_its_reason(app_client: TestClient) -> None:
    """One iteration cannot solve a turn-around: the turn keeps its (flown) kinematic
    plan with the refinement's reason, and with no turn refined the job fails with the
    result kept."""
    body = survey_body(lanes=2, intervals=8, max_iterations=1)
    body["tracking"] = {"include_gains": False, "disturbances": False}
    r = app_client.post("/v1/missions/survey", json=body, params={"wait": 120})
    assert r.status_code == 202, r.text
    job = app_client.get(r.headers["location"], params={"wait": 120}).json()
    assert job["state"] == "failed", job
    assert job["error"]["type"] == "/problems/survey-refinement-failed"
    assert job["error"]["field"] == "body.refine_turns"
    assert "leg 1" in job["error"]["detail"]
    result = job["result"]
    assert result["refinement"]["status"] == "failed"
    assert result["refinement"]["failed_legs"] == [1]
    turn = result["legs"][1]
    assert turn["status"] == "planned"  # the kinematic turn, flown in closed loop
    assert turn["refinement"]["status"] == "failed"
    assert "iteration_limit" in turn["refinement"]["reason"]
    assert "the OCP refinement failed" in turn["note"]
    assert result["needs_refinement"] == []  # every leg still has a flown trajectory


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"intervals": 1}, "body.refine_turns.intervals"),
        ({"intervals": 101}, "body.refine_turns.intervals"),  # the service's max_intervals
        ({"horizon_s": [40.0, 20.0]}, "body.refine_turns.horizon_s"),
        ({"objective": "time", "horizon_s": 30.0}, "body.refine_turns.horizon_s"),
        ({"horizon_s": 1e9}, "body.refine_turns.horizon_s"),
        ({"trim_rpm": 1000}, "body.refine_turns.trim_rpm"),  # not a survey option
        ({"warm_start": "bad"}, "body.refine_turns.warm_start"),
    ],
)
def test_bad_options_are_422_naming_the_field(
    app_client: TestClient, change: dict[str, Any], field: str
) -> None:
    body = survey_body()
    body["refine_turns"].update(change)
    r = app_client.post("/v1/missions/survey", json=body)
    assert r.status_code == 422, r.text
    assert r.headers["content-type"].startswith("application/problem+json")
    assert r.json()["field"] == field, r.json()


def test_a_bad_vehicle_or_area_is_422_before_any_job(app_client: TestClient) -> None:
    body = survey_body()
    body["actuators"] = {"preset": "torpedo-surge-rudder", "max_controls": [20.0, 10.0, 1.0]}
    r = app_client.post("/v1/missions/survey", json=body)
    assert r.status_code == 422 and r.json()["field"].startswith("body.actuators")
    body = survey_body()
    body["area"]["width_m"] = 1e7  # far more legs than max_survey_legs
    r = app_client.post("/v1/missions/survey", json=body)
    assert r.status_code == 422 and r.json()["field"].startswith("body.area")
    jobs = app_client.get("/v1/missions/survey/jobs").json()
    assert all(j["state"] != "queued" for j in jobs)


def test_unknown_jobs_and_cancel(app_client: TestClient) -> None:
    r = app_client.get("/v1/missions/survey/jobs/nope")
    assert r.status_code == 404 and r.json()["field"] == "path.job_id"
    body = survey_body(lanes=2, intervals=8, max_iterations=1)
    body["tracking"] = {"include_gains": False, "disturbances": False}
    created = app_client.post("/v1/missions/survey", json=body)
    assert created.status_code == 202
    # a refinement's id is not a survey job (one kind per resource)
    refinements = app_client.get("/v1/refinements").json()
    assert created.json()["id"] not in {j["id"] for j in refinements}
    cancelled = app_client.delete(created.headers["location"])
    if cancelled.status_code == 200:
        assert cancelled.json()["state"] == "cancelled"
    else:  # it ended before the cancel arrived
        assert cancelled.status_code == 409


def test_openapi_links_lead_from_the_post_to_the_job(app_client: TestClient) -> None:
    spec = app_client.get("/openapi.json").json()
    links = spec["paths"]["/v1/missions/survey"]["post"]["responses"]["202"]["links"]
    targets = {link["operationRef"] for link in links.values()}
    job_paths = [p for p in spec["paths"] if p.startswith("/v1/missions/survey/jobs/")]
    expected = {
        "#/paths/" + path.replace("~", "~0").replace("/", "~1") + "/" + method
        for path in job_paths
        for method in spec["paths"][path]
    }
    assert targets == expected and len(expected) >= 3
    assert all(link["parameters"] == {"job_id": "$response.body#/id"} for link in links.values())


def test_the_cli_runs_a_refined_survey_in_process(tmp_path: Path) -> None:
    import subprocess
    import sys

    body = copy.deepcopy(survey_body(lanes=2, intervals=8, max_iterations=1))
    body["tracking"] = {"include_gains": False, "disturbances": False}
    request = tmp_path / "survey.json"
    request.write_text(json.dumps(body))
    repo = Path(__file__).resolve().parents[2]
    out = subprocess.run(
        [sys.executable, "-m", "service.cli", "survey", str(request)],
        cwd=repo,
        env={**os.environ, "PYTHONPATH": str(repo)},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    # the JSON a job's result holds: the same schema, the refinement's outcome in it
    from service.schemas.survey import SurveyResponse

    SurveyResponse.model_validate(result)
    assert result["refinement"]["status"] == "failed"
    assert result["legs"][1]["refinement"]["status"] == "failed"


@pytest.mark.parametrize(
    ("status", "fails"),
    [("refined", False), ("partial", False), ("no_turns", False), ("failed", True)],
)
def test_only_a_survey_with_no_turn_refined_fails_its_job(status: str, fails: bool) -> None:
    result = {
        "refinement": {"status": status},
        "legs": [
            {"index": 1, "refinement": {"status": "failed", "reason": "infeasible"}},
            {"index": 3, "refinement": {"status": "refined", "reason": "solved"}},
        ],
    }
    error = tasks.judge_result("refined_survey", result)
    assert (error is not None) == fails
    if error is not None:
        assert error["type"] == "/problems/survey-refinement-failed"
        assert "leg 1: infeasible" in error["detail"] and "leg 3" not in error["detail"]


def test_a_robust_kinematic_turn_kept_over_its_refinement_does_not_fail_the_job() -> None:
    # two lanes of the schema GeoJSON survey's spacing, turning to port: the refinement
    # (30 intervals) flies nominally but ends 4.2 m off with the model error, and the
    # kinematic turn (the robust 29.7 s plan) 0.45 m (measured): the turn is kept
    from service.schemas.survey import SurveyRequest
    from service.usecases.survey import run_refined as run_refined_survey

    body = {
        "vehicle": "remus100-paper",
        "actuators": {"preset": "torpedo-surge-rudder"},
        "fluid": "viscous",
        "area": {
            "origin_ned": [0.0, 0.0, 10.0],
            "length_m": 100.0,
            "width_m": 24.1137,
            "lane_spacing_m": 24.1137,
            "side": "port",
        },
        "limits": {"max_speed_mps": 2.5, "max_angular_rate_radps": 0.5},
        "average_speed_mps": 1.6,
        "refine_turns": {"intervals": 30},
        # over half the default uncertainty box: across the whole box no kinematic plan
        # of this turn holds (docs/tracking.md), over half of it the 29.7 s plan does
        "tracking": {"uncertainty": {"drag_scale": [0.875, 1.15], "inertia_scale": [0.96, 1.04]}},
    }
    result = run_refined_survey(SurveyRequest.model_validate(body)).model_dump(mode="json")
    summary = result["refinement"]
    assert summary["status"] == "partial", summary
    assert summary["kept_legs"] == [1] and summary["refined_legs"] == []
    assert summary["failed_legs"] == []
    turn = result["legs"][1]
    assert turn["status"] == "planned" and turn["refinement"]["status"] == "kept"
    assert turn["verification"]["closed_loop"]["robust"] is True
    assert "the OCP refinement was not used" in turn["note"]
    assert turn["refinement"]["reason"].endswith("the kinematic turn is kept")
    assert any("1 kinematic turn(s) kept" in note for note in result["notes"])
    assert result["not_robust"] == [] and result["needs_refinement"] == []
    # the job of this request succeeds, its result as above
    assert tasks.judge_result("refined_survey", result) is None
