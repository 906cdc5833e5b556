"""ROS 2 type descriptions and their RIHS01 hashes, computed from deixis' IDL structs (beyond the paper).

From Iron on, every ROS 2 endpoint announces the hash of its message type in the DDS USER_DATA QoS
of its reader or writer, as ``typehash=RIHS01_<64 hex digits>;`` (``rmw_dds_common``'s
``encode_type_hash_for_user_data_qos``), and tools show it (``ros2 topic info -v``). The hash is
REP 2011's "ROS Interface Hashing Standard", version 01:

1. The type's *description*: its name (``pkg/msg/Name``) and fields, each a name and a type
   (``type_id``: the ``type_description_interfaces/msg/FieldType`` number; ``capacity``: an array's
   length or a bounded sequence's maximum, else 0; ``string_capacity``: a bounded string's maximum,
   else 0; ``nested_type_name``: the nested message's name, else ``""``), and the same for every
   message it references, directly or not, sorted by name. Constants and default values are not part
   of it.
2. That as JSON in exactly this key order (``type_description``, ``referenced_type_descriptions``;
   ``type_name``, ``fields``; ``name``, ``type``; ``type_id``, ``capacity``, ``string_capacity``,
   ``nested_type_name``), ASCII, with ``", "`` and ``": "`` separators (what ``json.dumps`` writes
   with ``separators=(", ", ": ")``).
3. ``RIHS01_`` and the SHA-256 of that text in lower-case hex.

The field types are read from the IDL structs' annotations (:mod:`deixis.ros.messages`), so the
structs that put the bytes on the wire are also the source of the hashes. A ``.msg`` ``char`` is an
IDL ``uint8`` (type id 3), ``byte`` an ``octet`` (16). The tests check the descriptions field by
field against the ``.msg`` definitions as ``rosbags`` parses them, and the hash function against
hashes ROS 2 itself published (``rosbag2``'s test bags).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import typing
from typing import Any

from deixis.errors import InputError

__all__ = [
    "FIELD_TYPE_IDS",
    "field_type",
    "individual_description",
    "rihs01",
    "type_description",
    "type_hash",
    "user_data",
]

#: ``type_description_interfaces/msg/FieldType`` ids of the basic types; an array adds 48, a bounded
#: sequence 96, an unbounded sequence 144.
FIELD_TYPE_IDS: dict[str, int] = {
    "nested": 1,
    "int8": 2,
    "uint8": 3,
    "int16": 4,
    "uint16": 5,
    "int32": 6,
    "uint32": 7,
    "int64": 8,
    "uint64": 9,
    "float32": 10,
    "float64": 11,
    "char": 13,
    "bool": 15,
    "byte": 16,
    "string": 17,
    "bounded_string": 21,
}
_ARRAY, _BOUNDED_SEQUENCE, _SEQUENCE = 48, 96, 144


def _struct_name(cls: Any) -> str | None:
    """``pkg/msg/Name`` when ``cls`` is one of the IDL structs, else None."""
    from cyclonedds.idl import IdlStruct

    if not (isinstance(cls, type) and issubclass(cls, IdlStruct) and dataclasses.is_dataclass(cls)):
        return None
    from deixis.ros.messages import ros_type_name

    return ros_type_name(cls)


def _basic(annotation: Any) -> tuple[int, int, str]:
    """``(type_id, string_capacity, nested_type_name)`` of a non-collection field annotation."""
    from cyclonedds.idl.types import bounded_str

    nested = _struct_name(annotation)
    if nested is not None:
        return FIELD_TYPE_IDS["nested"], 0, nested
    if annotation is bool:
        return FIELD_TYPE_IDS["bool"], 0, ""
    if annotation is str:
        return FIELD_TYPE_IDS["string"], 0, ""
    if typing.get_origin(annotation) is typing.Annotated:
        _, *extra = typing.get_args(annotation)
        for holder in extra:
            if isinstance(holder, bounded_str):
                return FIELD_TYPE_IDS["bounded_string"], int(holder.max_length), ""
            if isinstance(holder, str) and holder in FIELD_TYPE_IDS and holder not in ("nested", "string"):
                return FIELD_TYPE_IDS[holder], 0, ""
    raise InputError(f"no ROS 2 field type for the IDL annotation {annotation!r}")


def field_type(annotation: Any) -> dict[str, Any]:
    """The ``FieldType`` of one IDL struct field annotation (module docstring, step 1)."""
    from cyclonedds.idl.types import array, sequence

    if typing.get_origin(annotation) is typing.Annotated:
        for holder in typing.get_args(annotation)[1:]:
            if isinstance(holder, array | sequence):
                type_id, string_capacity, nested = _basic(holder.subtype)
                if isinstance(holder, array):
                    offset, capacity = _ARRAY, int(holder.length)
                elif holder.max_length:
                    offset, capacity = _BOUNDED_SEQUENCE, int(holder.max_length)
                else:
                    offset, capacity = _SEQUENCE, 0
                return {
                    "type_id": type_id + offset,
                    "capacity": capacity,
                    "string_capacity": string_capacity,
                    "nested_type_name": nested,
                }
    type_id, string_capacity, nested = _basic(annotation)
    return {"type_id": type_id, "capacity": 0, "string_capacity": string_capacity, "nested_type_name": nested}


def _fields(cls: type) -> list[tuple[str, Any]]:
    hints = typing.get_type_hints(cls, include_extras=True)
    return [(f.name, hints[f.name]) for f in dataclasses.fields(cls)]


def individual_description(cls: type) -> dict[str, Any]:
    """The ``IndividualTypeDescription`` of one IDL struct: its name and its fields, in order."""
    name = _struct_name(cls)
    if name is None:
        raise InputError(f"{cls!r} is not one of deixis' ROS 2 IDL structs")
    return {
        "type_name": name,
        "fields": [{"name": field, "type": field_type(annotation)} for field, annotation in _fields(cls)],
    }


def _nested_structs(cls: type) -> list[type]:
    from cyclonedds.idl.types import array, sequence

    out = []
    for _, annotation in _fields(cls):
        candidates = [annotation]
        if typing.get_origin(annotation) is typing.Annotated:
            candidates += [
                h.subtype for h in typing.get_args(annotation)[1:] if isinstance(h, array | sequence)
            ]
        out += [c for c in candidates if _struct_name(c) is not None]
    return out


def type_description(cls: type) -> dict[str, Any]:
    """The full ``TypeDescription`` of an IDL struct: its own and every referenced one, sorted by name."""
    top = individual_description(cls)
    referenced: dict[str, dict[str, Any]] = {}
    stack = _nested_structs(cls)
    while stack:
        nested = stack.pop()
        desc = individual_description(nested)
        if desc["type_name"] not in referenced:
            referenced[desc["type_name"]] = desc
            stack += _nested_structs(nested)
    return {
        "type_description": top,
        "referenced_type_descriptions": [referenced[k] for k in sorted(referenced)],
    }


def rihs01(description: dict[str, Any]) -> str:
    """The RIHS01 hash of a full type description (module docstring, steps 2-3).

    ``description`` has the keys ``type_description`` and ``referenced_type_descriptions``; fields
    may carry a ``default_value``, which is left out as the standard says. Key order inside is
    normalised, so a description built in any order hashes the same.
    """

    def individual(d: dict[str, Any]) -> dict[str, Any]:
        return {
            "type_name": str(d["type_name"]),
            "fields": [
                {
                    "name": str(f["name"]),
                    "type": {
                        "type_id": int(f["type"]["type_id"]),
                        "capacity": int(f["type"]["capacity"]),
                        "string_capacity": int(f["type"]["string_capacity"]),
                        "nested_type_name": str(f["type"]["nested_type_name"]),
                    },
                }
                for f in d["fields"]
            ],
        }

    try:
        canonical = {
            "type_description": individual(description["type_description"]),
            "referenced_type_descriptions": [
                individual(d) for d in description["referenced_type_descriptions"]
            ],
        }
    except (KeyError, TypeError, ValueError) as err:
        raise InputError(f"not a ROS 2 type description: {err!r}") from err
    text = json.dumps(canonical, ensure_ascii=True, allow_nan=False, separators=(", ", ": "))
    return "RIHS01_" + hashlib.sha256(text.encode("utf-8")).hexdigest()


@functools.cache
def type_hash(cls: type) -> str:
    """The RIHS01 hash of an IDL struct's ROS 2 message type.

    For example ``RIHS01_df668c74...`` for :class:`~deixis.ros.messages.String`.
    """
    return rihs01(type_description(cls))


def user_data(cls: type) -> bytes:
    """The USER_DATA of a reader or writer of ``cls`` as ROS 2 sets it: ``typehash=RIHS01_...;``."""
    return f"typehash={type_hash(cls)};".encode("ascii")
