"""The boundary between Python and the compiled step, defined once.

Everything both sides of the C++ (``src/``) must agree on lives here: the structures passed
through ctypes (their fields, in order, with their types and counts), the return codes of
``ph_run``, the failure codes, the contact modes, the event kinds and the other enums.
The build (:mod:`pinhop.sim.native.build`) generates the C++ header ``ph_layout.h`` from
this module (:func:`header`) into its build directory; :mod:`pinhop.sim.native` builds
the ctypes structures from it and, at load time, compares every field of the compiled
library (name, offset, type, count, and each structure's size) with them.

This module must stay importable on its own (the build hook loads it by path, before pinhop
is installed): standard library only.
"""

from __future__ import annotations

#: Bump when an exported function's signature (src/api.cpp, src/probes.h) changes (the
#: layouts are checked field by field, the signatures are not).
ABI_VERSION = 6

#: Field types: name -> (C++ type, ctypes type name).
TYPES = {
    "f64": ("double", "c_double"),
    "i32": ("int32_t", "c_int32"),
    "i64": ("int64_t", "c_int64"),
    "ptr": ("void*", "c_void_p"),
}

#: Structures: name -> [(field, type, count)]. ``count > 1`` is an array.
STRUCTS: dict[str, list[tuple[str, str, int]]] = {
    # Settings of a run (one per Simulator).
    "PhConfig": [
        ("dt_flight", "f64", 1),
        ("dt_stance", "f64", 1),
        ("lift_off", "f64", 1),  # clearance of a take-off [m]
        ("event_tol", "f64", 1),  # event location tolerance on the step length [s]
        ("riser_depth", "f64", 1),  # a touch-down deeper than this at a terrain jump [m]
        ("diverged", "f64", 1),  # speed beyond which the state diverged
        ("min_cog", "f64", 1),  # failure criteria, NaN: disabled
        ("max_tilt", "f64", 1),
        ("zmp_tol", "f64", 1),
        ("max_slip", "f64", 1),
        ("max_pen", "f64", 1),
        ("toe", "f64", 1),
        ("heel", "f64", 1),
        ("k", "f64", 1),  # ground
        ("c", "f64", 1),
        ("mu", "f64", 1),
        ("kt", "f64", 1),
        ("ct", "f64", 1),
        ("control_period", "f64", 1),  # NaN: the command at every step
        ("mass", "f64", 1),
        ("floor", "f64", 5),  # effective inertia floor per DOF [kg m^2]
        ("gravity", "f64", 2),
        ("effort", "f64", 3),  # torque limit (ankle, knee, hip) [N m]; inf: none
        ("speed_limit", "f64", 3),  # speed at which the torque reaches 0 [rad/s]; inf: none
        ("projection", "i32", 1),  # 1: flight invariants projected
        ("integrator", "i32", 1),  # INTEGRATOR_*
        ("max_tip", "f64", 1),  # largest rotation of a pivoting foot [rad], NaN: none
    ],
    # The state of a run, as ph_run leaves it (and reads it back).
    "PhState": [
        ("t", "f64", 1),
        ("q", "f64", 6),
        ("v", "f64", 5),
        ("anchor", "f64", 2),
        ("slip", "f64", 1),
        ("step_start_x", "f64", 1),
        ("last_zmp", "f64", 1),  # NaN: none
        ("inv_t0", "f64", 1),
        ("inv_com0", "f64", 2),
        ("inv_vcom0", "f64", 2),
        ("inv_mu", "f64", 1),
        ("command_time", "f64", 1),
        ("due_at", "f64", 1),
        ("force", "f64", 2),  # the ground force of the current state (0 in flight)
        ("event_t", "f64", 1),
        ("event_foot", "f64", 2),
        ("failure_value", "f64", 3),  # the numbers of a failure's message
        ("steps", "i64", 1),
        ("log_size", "i64", 1),  # rows written
        ("log_limit", "i64", 1),  # ph_run returns R_BUFFER when log_size reaches it
        ("mode", "i32", 1),  # FLIGHT / LOADED / UNLOADED
        ("event_kind", "i32", 1),  # EVENT_* of the last phase event, -1: none
        ("failure", "i32", 1),  # FAILURE_*
        ("fresh", "i32", 1),  # 1: a new command source, evaluate it at once
        ("recorded", "i32", 1),  # 1: the current row is already in the log
        ("poll_every_step", "i32", 1),  # 1: return R_RECORDED after every row
        ("record_only", "i32", 1),  # 1: record the current row and return
        ("push_force", "f64", 2),  # external force on a body, world axes [N]
        ("push_point", "f64", 2),  # its point in the body joint's frame [m]
        ("push_joint", "i32", 1),  # the body's joint index, 0: no external force
        ("pivot", "f64", 2),  # PIVOT: the point P the foot turns about [m]
        ("pivot_normal", "f64", 2),  # the surface normal at P
        ("pivot_length", "f64", 1),  # the strut's rest length |A - P| at the switch [m]
        ("pivot_angle", "f64", 1),  # the strut's angle at the switch [rad]
        ("pivot_turn", "f64", 1),  # +1: the foot turns counter-clockwise, -1: clockwise
        ("pivot_tau", "f64", 1),  # the ankle torque of the current step [N m]
    ],
    # Where the commands come from: a schedule (table) or one held command.
    "PhSource": [
        ("start", "f64", 1),
        ("step", "f64", 1),
        ("duration", "f64", 1),
        ("valid_until", "f64", 1),
        ("kp", "f64", 3),
        ("kd", "f64", 3),
        ("window", "f64", 2),
        ("bounds", "f64", 2),
        ("foothold", "f64", 2),
        ("levers", "f64", 2),
        ("q_ref", "f64", 3),
        ("v_ref", "f64", 3),
        ("tau_ff", "f64", 3),
        ("rows", "ptr", 1),  # (n, 12) doubles of a ReferenceTable
        ("n", "i64", 1),
        ("kind", "i32", 1),  # SOURCE_*
        ("has_window", "i32", 1),
        ("has_bounds", "i32", 1),
        ("has_sink", "i32", 1),
    ],
    # The log buffers ph_run writes rows into (from PhState.log_size on).
    "PhLog": [
        ("t", "ptr", 1),  # (N,) f64
        ("q", "ptr", 1),  # (N, 6) f64
        ("v", "ptr", 1),  # (N, 5) f64
        ("tau", "ptr", 1),  # (N, 5) f64
        ("phase", "ptr", 1),  # (N,) int8
        ("foot", "ptr", 1),  # (N, 2) f64
        ("grf", "ptr", 1),  # (N, 2) f64
        ("zmp", "ptr", 1),  # (N,) f64
        ("zmp_valid", "ptr", 1),  # (N,) bool
        ("saturated", "ptr", 1),  # (N, 3) bool
    ],
}

#: Enumerations: name -> value (emitted as ``constexpr int``).
ENUMS: dict[str, int] = {
    # ph_run's return codes
    "R_END": 0,  # the end time (or the stop's end time) was reached
    "R_EVENT": 1,  # a touch-down or take-off (PhState.event_*)
    "R_EXPIRED": 2,  # the schedule expired
    "R_FAILED": 3,  # a failure criterion (PhState.failure)
    "R_BUFFER": 4,  # the log reached log_limit (a chunk boundary or a full buffer)
    "R_RECORDED": 5,  # a row was recorded (poll_every_step or record_only)
    "R_CONTROL": 6,  # a held command is due (a control instant)
    "R_ERROR": -1,  # ph_error says why
    # contact modes
    "FLIGHT": 0,
    "LOADED": 1,  # stance, the ground pushing
    "UNLOADED": 2,  # stance, below the surface line with the force clipped to zero
    "PIVOT": 3,  # stance, the foot turning about the end of its support
    # event kinds: the first two are the log's (pinhop.sim.log TOUCHDOWN, TAKEOFF)
    "EVENT_NONE": -1,
    "EVENT_TOUCHDOWN": 0,
    "EVENT_TAKEOFF": 1,
    "EVENT_UNLOAD": 2,
    "EVENT_RELOAD": 3,
    "EVENT_FLAT": 4,  # a pivoting foot back flat
    # failures
    "FAILURE_NONE": 0,
    "FAILURE_DIVERGED": 1,
    "FAILURE_LOW_COG": 2,
    "FAILURE_TILT": 3,
    "FAILURE_PENETRATION": 4,
    "FAILURE_TIPPED": 5,
    "FAILURE_SLIPPED": 6,
    "FAILURE_RISER": 7,
    "FAILURE_ROLLED": 8,  # a pivoting foot turned beyond max_tip
    # integrators
    "INTEGRATOR_IMPLICIT": 0,
    "INTEGRATOR_EULER": 1,
    # command sources
    "SOURCE_SCHEDULE": 0,
    "SOURCE_COMMAND": 1,
}

#: Short failure kinds of the failure codes (SimulationResult.failure.kind).
FAILURE_KINDS = {1: "diverged", 2: "fell", 3: "fell", 4: "penetration", 5: "tipped",
                 6: "slipped", 7: "riser", 8: "tipped"}


def _field_table() -> list[tuple[str, str, str, int]]:
    return [
        (struct, name, kind, count)
        for struct, fields in STRUCTS.items()
        for name, kind, count in fields
    ]


def describe() -> list[tuple[str, str, str, int]]:
    """Every field as ``(structure, field, type, count)``, in the generated table's order."""
    return _field_table()


def header() -> str:
    """The C++ header ``ph_layout.h`` (structures, enums, and tables of both for the loader)."""
    lines = [
        "// Generated from pinhop/sim/native/layout.py by pinhop/sim/native/build.py: do not edit.",
        "#pragma once",
        "#include <cstddef>",
        "#include <cstdint>",
        "",
        f"constexpr int kAbiVersion = {ABI_VERSION};",
        "",
    ]
    for name, value in ENUMS.items():
        lines.append(f"constexpr int {name} = {value};")
    lines.append("")
    for struct, fields in STRUCTS.items():
        lines.append(f"struct {struct} {{")
        for field, kind, count in fields:
            ctype = TYPES[kind][0]
            suffix = f"[{count}]" if count > 1 else ""
            lines.append(f"  {ctype} {field}{suffix};")
        lines.append("};")
        lines.append("")
    lines.append("struct PhFieldInfo { const char* structure; const char* name; long offset; "
                 "const char* type; int count; };")
    lines.append("static const PhFieldInfo kPhFields[] = {")
    for struct, field, kind, count in _field_table():
        lines.append(f'  {{"{struct}", "{field}", static_cast<long>(offsetof({struct}, {field})), '
                     f'"{kind}", {count}}},')
    lines.append("};")
    lines.append("static const int kPhFieldCount = sizeof(kPhFields) / sizeof(kPhFields[0]);")
    lines.append("struct PhStructInfo { const char* name; long size; };")
    lines.append("static const PhStructInfo kPhStructs[] = {")
    for struct in STRUCTS:
        lines.append(f'  {{"{struct}", static_cast<long>(sizeof({struct}))}},')
    lines.append("};")
    lines.append(f"static const int kPhStructCount = {len(STRUCTS)};")
    lines.append("struct PhEnumInfo { const char* name; int value; };")
    lines.append("static const PhEnumInfo kPhEnums[] = {")
    for name in ENUMS:
        lines.append(f'  {{"{name}", {name}}},')
    lines.append("};")
    lines.append(f"static const int kPhEnumCount = {len(ENUMS)};")
    lines.append("")
    return "\n".join(lines)
