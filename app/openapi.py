"""The OpenAPI document: request schemas, examples, problem responses, field descriptions.

The routes read their bodies raw (see :mod:`app.routes`), so FastAPI does not know the request
models; this module adds them from the planner's pydantic models, attaches the request
examples ("Try it out" in /docs), declares every error response as application/problem+json,
and fills in a description for any schema property that lacks one. The result is
deterministic, which lets ``openapi/openapi.json`` be committed and checked by a test.
"""

from __future__ import annotations

import copy
import json
from typing import Any

from fastapi import FastAPI
from fastapi.openapi.utils import get_openapi

from app.envelopes import EnvelopeRequest
from app.routes import PLAN_BODY
from app.settings import Settings
from planner.answer.document import ProblemDocument
from planner.answer.schemas import PlanRequest
from planner.robot.builtin import builtin_names, get_builtin
from planner.robot.model import robot_to_dict

REF = "#/components/schemas/{model}"
PROBLEM_MEDIA_TYPE = "application/problem+json"

DESCRIPTION = """\
Plans how a humanoid robot (HRP-2) steps over a large obstacle dynamically, in the sagittal
plane, after Verrelst et al.: the feasibility of the straddle, footholds, and a whole-body
motion whose multibody ZMP stays inside the support region.

**Units**: SI throughout (m, s, kg, rad). **Frame**: `x` forward, `z` up, origin on the floor
under the ankles of the initial stance. Angles are counter-clockwise positive with x to the
right and z up (a positive foot pitch lifts the toe; a positive trunk pitch leans back).

**Errors** are `application/problem+json` (RFC 9457) with `type`, `title`, `status`, `detail`,
and for invalid input `errors: [{loc, msg}]`.

**Determinism**: the same request gives the same response bytes, except
`diagnostics.timings_ms` (wall-clock measurements); ask for `?timings=false` to have them
left out of the body (they are still sent in the `Server-Timing` header).

**Auth**: when the service is started with `STEPOVER_API_KEY`, every `/v1` call needs
`Authorization: Bearer <key>`; health, metrics and docs stay open.
"""

PAPER = {"obstacle": {"height": 0.20, "width": 0.05, "distance": 1.0}}


def _robot_example() -> dict[str, Any]:
    model = robot_to_dict(get_builtin("hrp2"))
    model.pop("notes", None)
    model["name"] = "hrp2-copy"
    return model


def _urdf_example() -> dict[str, Any]:
    return {
        "urdf": "<robot name='biped'> ... </robot>",
        "legs": {
            side: {
                "hip": f"{side}_hip_pitch",
                "knee": f"{side}_knee",
                "ankle": f"{side}_ankle_pitch",
            }
            for side in ("left", "right")
        },
        "reference_posture": {"left_shoulder_pitch": 0.2, "right_shoulder_pitch": 0.2},
    }


def plan_examples() -> dict[str, dict[str, Any]]:
    return {
        "paper": {
            "summary": "The paper's case: 0.20 m high, 0.05 m wide, 1.0 m ahead",
            "value": PAPER,
        },
        "left_first": {
            "summary": "Left leg first, wider safety margins",
            "value": {
                **PAPER,
                "first_leg": "left",
                "safety_margin": {"horizontal": 0.04, "vertical": 0.04},
            },
        },
        "refined": {
            "summary": "With the refinement: the optimisation run on the plan (at most 5 s)",
            "value": {**PAPER, "refine": {"enabled": True, "max_wall_time": 5.0}},
        },
        "within_joint_limits": {
            "summary": "Every joint within the robot's range, the hip's included "
            "(0.20 x 0.02 m, 2 cm margins)",
            "value": {
                "obstacle": {"height": 0.20, "width": 0.02, "distance": 1.0},
                "safety_margin": {"horizontal": 0.02, "vertical": 0.02},
                "enforce_hip_range": True,
            },
        },
        "too_tall": {
            "summary": "An obstacle too tall to step over (plan: 422; feasibility: false)",
            "value": {"obstacle": {"height": 0.60, "width": 0.30, "distance": 1.0}},
        },
        "talos": {
            "summary": "Talos (needs the robots extra): 0.10 x 0.05 m, 1.0 m ahead",
            "value": {
                "obstacle": {"height": 0.10, "width": 0.05, "distance": 1.0},
                "robot": "talos",
            },
        },
        "urdf_robot": {
            "summary": "A robot given by its URDF and its legs' pitch joints (shortened URDF)",
            "value": {**PAPER, "robot": _urdf_example()},
        },
        "custom_robot": {
            "summary": "A full robot model instead of a built-in name",
            "value": {**PAPER, "robot": _robot_example()},
        },
    }


def batch_examples() -> dict[str, dict[str, Any]]:
    return {
        "two": {
            "summary": "The paper's case and a taller obstacle, plus an invalid item",
            "value": [
                PAPER,
                {"obstacle": {"height": 0.15, "width": 0.10, "distance": 0.8}},
                {"obstacle": {"height": -1.0, "width": 0.05, "distance": 1.0}},
            ],
        }
    }


# Descriptions for properties whose models do not carry one (units in the text).
_FALLBACK_DESCRIPTIONS: dict[tuple[str, str], str] = {
    ("PlanRequest", "obstacle"): "the obstacle: a rectangle on the floor from `distance` to "
    "`distance + width`, `height` high (m)",
    ("PlanRequest", "safety_margin"): "the safety boundary grows the obstacle by `horizontal` on "
    "both vertical faces and by `vertical` on top; no part of a leg may enter it (m)",
    ("PlanRequest", "gait"): "approach gait: step lengths, swing heights and timing (m, s)",
    ("PlanRequest", "refine"): "the second stage's optimisation run once more on the "
    "returned plan until its cost settles (s)",
    ("GaitIn", "step_times"): "durations of the walking phases (s)",
    ("RobotModelIn", "foot"): "foot geometry: ankle to heel and to toe tip (m)",
    ("RobotModelIn", "links"): "mass (kg), CoM [x, z] in the link frame (m) and sagittal "
    "inertia about the CoM (kg m²) of each link",
    ("RobotModelIn", "outlines"): "polygons/polylines in the link frames used by the clearance "
    "checks ([x, z] points, m)",
    ("RobotDocument", "foot"): "foot geometry: ankle to heel and to toe tip (m)",
    ("RobotDocument", "links"): "mass (kg), CoM [x, z] in the link frame (m) and sagittal "
    "inertia about the CoM (kg m²) of each link",
    ("RobotDocument", "outlines"): "polygons/polylines in the link frames used by the clearance "
    "checks ([x, z] points, m)",
    ("UrdfLegsIn", "left"): "the left leg's pitch joints (URDF joint names)",
    ("UrdfLegsIn", "right"): "the right leg's pitch joints (URDF joint names)",
    ("LinksIn", "trunk"): "the trunk (HAT), frame at the hip",
    ("LinksIn", "thigh"): "each thigh, frame at the hip",
    ("LinksIn", "shank"): "each shank, frame at the knee",
    ("LinksIn", "foot"): "each foot, frame at the ankle",
}


def _without_null_defaults(schema: Any) -> Any:
    """The schema without its ``"default": null`` entries: FastAPI leaves them out of the
    models it documents for a response (the robot model's FootIn, JointLimitsIn, ... are
    in plan documents and requests alike), pydantic keeps them; the rest must agree."""
    if isinstance(schema, dict):
        return {
            k: _without_null_defaults(v)
            for k, v in schema.items()
            if not (k == "default" and v is None)
        }
    if isinstance(schema, list):
        return [_without_null_defaults(v) for v in schema]
    return schema


def _add_schemas(components: dict[str, Any], model_schema: dict[str, Any], name: str) -> None:
    defs = model_schema.pop("$defs", {})
    for key, value in [*defs.items(), (name, model_schema)]:
        existing = components.get(key)
        if existing is not None and _without_null_defaults(existing) != _without_null_defaults(
            value
        ):
            # Same name, different shape (e.g. FastAPI's output-mode variant of a model):
            # failing here beats silently documenting the wrong one.
            raise RuntimeError(f"OpenAPI schema name clash: {key}")
        components[key] = value


def _request_body(kind: str, batch_max: int) -> dict[str, Any]:
    ref = {"$ref": REF.format(model="PlanRequest")}
    if kind == "single":
        return {
            "required": True,
            "description": "a plan request (JSON; NaN and Infinity are rejected)",
            "content": {"application/json": {"schema": ref, "examples": plan_examples()}},
        }
    items = {
        "anyOf": [
            ref,
            {"description": "any other value: answered with that item's problem document"},
        ]
    }
    return {
        "required": True,
        "description": f"a JSON array of 1 to {batch_max} plan requests; each item is "
        "validated on its own",
        "content": {
            "application/json": {
                "schema": {"type": "array", "minItems": 1, "maxItems": batch_max, "items": items},
                "examples": batch_examples(),
            }
        },
    }


def _fill_descriptions(schemas: dict[str, Any]) -> None:
    for model, schema in schemas.items():
        for prop, sub in schema.get("properties", {}).items():
            if "description" not in sub:
                text = _FALLBACK_DESCRIPTIONS.get((model, prop))
                if text is not None:
                    sub["description"] = text


def _restrict_robot_names(schemas: dict[str, Any]) -> None:
    # The request model takes any string and rejects unknown names; the docs list the names.
    robot = schemas["PlanRequest"]["properties"]["robot"]
    for option in robot.get("oneOf", robot.get("anyOf", [])):
        if option.get("type") == "string":
            option["enum"] = builtin_names()


def _problem_responses(op: dict[str, Any]) -> None:
    problem = {"schema": {"$ref": REF.format(model="ProblemDocument")}}
    for code, resp in op.get("responses", {}).items():
        if int(code) >= 400:
            resp["content"] = {PROBLEM_MEDIA_TYPE: copy.deepcopy(problem)}
            if code == "422" and resp.get("description") == "Validation Error":
                resp["description"] = "invalid input"


def _unreferenced(schema: dict[str, Any], name: str) -> bool:
    return f'"{REF.format(model=name)}"' not in json.dumps(schema)


def build_openapi(app: FastAPI, settings: Settings) -> dict[str, Any]:
    schema = get_openapi(
        title=app.title,
        version=app.version,
        description=app.description,
        routes=app.routes,
        tags=app.openapi_tags,
    )
    schemas = schema.setdefault("components", {}).setdefault("schemas", {})
    _add_schemas(schemas, PlanRequest.model_json_schema(ref_template=REF), "PlanRequest")
    _add_schemas(schemas, EnvelopeRequest.model_json_schema(ref_template=REF), "EnvelopeRequest")
    if "ProblemDocument" not in schemas:  # FastAPI adds it when a response model uses it
        problem = ProblemDocument.model_json_schema(ref_template=REF)
        _add_schemas(schemas, problem, "ProblemDocument")
    _restrict_robot_names(schemas)
    _fill_descriptions(schemas)

    for path_item in schema.get("paths", {}).values():
        for op in path_item.values():
            kind = op.pop(PLAN_BODY, None)
            if kind is not None:
                op["requestBody"] = _request_body(kind, settings.batch_max)
            _problem_responses(op)
            tags = op.get("tags", [])
            if settings.api_key is not None and any(t in ("planning", "envelope") for t in tags):
                op["security"] = [{"bearerAuth": []}]

    schema["components"]["securitySchemes"] = {
        "bearerAuth": {
            "type": "http",
            "scheme": "bearer",
            "description": "only when the service runs with STEPOVER_API_KEY set",
        }
    }
    for name in ("HTTPValidationError", "ValidationError"):
        if name in schemas and _unreferenced(schema, name):
            del schemas[name]
    return schema


def dumps_openapi(schema: dict[str, Any]) -> str:
    """The committed form: sorted keys, two-space indent, UTF-8, trailing newline."""
    return json.dumps(schema, sort_keys=True, indent=2, ensure_ascii=False) + "\n"
