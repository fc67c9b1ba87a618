"""Track files: the plain-data (TOML) schema of a :class:`~jaxtrack.Track`, read and written.

`Track.from_toml`, `Track.from_dict` and `Track.to_dict` call these; the schema is that of
`jaxtrack/data/paper_track.toml`. Every error names the table, the key, its value and unit.
"""

import math
import tomllib
from pathlib import Path

from jaxtrack.model.track import Arc, Straight, Transition, check_value


def read_toml(path: str | Path) -> dict:
    """The plain data of a track file (validated by :func:`parse` when built)."""
    with open(path, "rb") as fh:
        return tomllib.load(fh)


def to_dict(track) -> dict:
    """`Track.to_dict`: the plain-data description in the TOML schema (concrete leaves).

    Radius and cant height are recovered from curvature and cant angle, rounded to 15 digits.
    """

    def num(x, digits=17):
        return float(f"{float(x):.{digits}g}")

    segs = []
    for i, kind in enumerate(track.kinds):
        d = (
            {"type": kind}
            if kind in ("straight", "arc")
            else {"type": "transition", "kind": kind}
        )
        d["length_m"] = num(track.seg_length[i])
        if kind == "arc":
            k = float(track.curvature_start[i])
            d["radius_m"] = num(1.0 / abs(k), 15)
            cant = math.copysign(float(track.cant_base), k) * math.sin(float(track.cant_start[i]))
            d["cant_m"] = num(cant, 15)
            d["direction"] = "left" if k > 0 else "right"
        segs.append(d)
    return {"name": track.name, "cant_base_m": num(track.cant_base),
            "smoothing_m": num(track.smoothing), "segment": segs}  # fmt: skip


# TOML tables: (required keys, optional keys); keys ending in _m are numbers in m.
SCHEMA = {
    "track": (("cant_base_m", "segment"), ("name", "smoothing_m")),
    "straight": (("type", "length_m"), ()),
    "transition": (("type", "length_m"), ("kind",)),
    "arc": (("type", "length_m", "radius_m", "cant_m", "direction"), ()),
}
RULE = {"cant_m": "finite", "smoothing_m": ">= 0"}  # otherwise "> 0"


def _fields(where: str, d: dict, table: str) -> dict:
    """Check the keys and values of one TOML table; errors name key, value, unit and table."""
    required, optional = SCHEMA[table]
    for key in d:
        if key not in required + optional:
            raise ValueError(
                f"{where}: unknown key '{key}' = {d[key]!r}; expected {required + optional}"
            )
    for key in required:
        if key not in d:
            raise ValueError(
                f"{where}: missing required key '{key}'" + " (in m)" * key.endswith("_m")
            )
    for key, value in d.items():
        if key == "segment":
            if not isinstance(value, list) or not value:
                raise ValueError(
                    f"{where}: 'segment' = {value!r} must be a non-empty array of tables"
                )
        elif not key.endswith("_m"):
            if not isinstance(value, str):
                raise ValueError(f"{where}: '{key}' = {value!r} must be a string")
        elif isinstance(value, bool) or not isinstance(value, int | float):
            raise ValueError(f"{where}: '{key}' = {value!r} must be a number in m")
        else:
            check_value(f"{where}: '{key}'", value, "m", RULE.get(key, "> 0"))
    return d


def parse(d: dict) -> dict:
    """Validate the TOML schema and turn it into `Track.from_segments` arguments."""
    _fields("track", d, "track")
    segments = []
    for i, sd in enumerate(d["segment"]):
        where = f"segment[{i}]"
        typ = sd.get("type") if isinstance(sd, dict) else None
        if typ not in ("straight", "transition", "arc"):
            raise ValueError(f"{where}: 'type' = {typ!r} must be straight, transition or arc")
        v = _fields(f"{where} ({typ})", sd, typ)
        try:
            if typ == "straight":
                segments.append(Straight(float(v["length_m"])))
            elif typ == "transition":
                segments.append(Transition(float(v["length_m"]), v.get("kind", "cubic_parabola")))
            else:
                args = (float(v[k]) for k in ("length_m", "radius_m", "cant_m"))
                segments.append(Arc(*args, v["direction"]))
        except ValueError as e:
            raise ValueError(f"{where}: {e}") from None
    smoothing, name = float(d.get("smoothing_m", 2.0)), d.get("name", "track")
    return dict(
        segments=segments, cant_base=float(d["cant_base_m"]), smoothing=smoothing, name=name
    )


__all__ = ["SCHEMA", "parse", "read_toml", "to_dict"]
