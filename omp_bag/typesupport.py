"""
Message types by name: their complete .msg definition and their type hash.

A type name is ``pkg/msg/Type``. Definitions come from ``<share>/pkg/msg/Type.msg`` (the
share folders of AMENT_PREFIX_PATH, then this interpreter's prefix, where the pip-installed
ROS puts them) and are assembled as rosbag2 does for its ``ros2msg`` schemas: the type's
text, then each dependency not yet written, depth first in sorted order, after a line of 80
'=' and a line ``MSG: pkg/Type``. The hash is the RIHS01 string from ``Type.json``.
"""

from __future__ import annotations

import functools
import json
import os
from pathlib import Path
import re
import sys

from omp_bag.errors import BagError

_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_PRIMITIVES = {
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16', 'int32',
    'uint32', 'int64', 'uint64', 'string'}
DELIMITER = '=' * 80


def split(type_name: str) -> tuple[str, str]:
    """('pkg', 'Type') of 'pkg/msg/Type' or 'pkg/Type'."""
    parts = type_name.split('/')
    if len(parts) == 3 and parts[1] == 'msg':
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise BagError(f'not a message type name: {type_name!r}')


def _share_dirs() -> list[Path]:
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p] + [
        sys.prefix]
    return [Path(p) / 'share' for p in prefixes]


def _interface_file(type_name: str, suffix: str) -> Path:
    pkg, name = split(type_name)
    for share in _share_dirs():
        candidate = share / pkg / 'msg' / f'{name}{suffix}'
        if candidate.is_file():
            return candidate
    raise BagError(f"no {name}{suffix} for {type_name} in {', '.join(map(str, _share_dirs()))}")


@functools.lru_cache(maxsize=None)
def _msg_text(type_name: str) -> str:
    return _interface_file(type_name, '.msg').read_text(encoding='utf-8')


def _dependencies(type_name: str) -> list[str]:
    pkg, _ = split(type_name)
    deps = set()
    for field_type in _FIELD_TYPE.findall(_msg_text(type_name)):
        if field_type not in _PRIMITIVES:
            deps.add(field_type if '/' in field_type else f'{pkg}/{field_type}')
    return sorted(deps)


@functools.lru_cache(maxsize=None)
def definition(type_name: str) -> str:
    """Return the complete ros2msg definition of a type, as rosbag2 stores it in MCAP schemas."""
    seen: set[str] = set()

    def text_with_dependencies(name: str) -> str:
        out = _msg_text(name)
        for dep in _dependencies(name):
            if dep not in seen:
                seen.add(dep)
                out += f'\n{DELIMITER}\nMSG: {dep}\n' + text_with_dependencies(dep)
        return out

    return text_with_dependencies(type_name)


@functools.lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """Return the RIHS01 type description hash of a type."""
    data = json.loads(_interface_file(type_name, '.json').read_text(encoding='utf-8'))
    wanted = '/'.join((split(type_name)[0], 'msg', split(type_name)[1]))
    for entry in data.get('type_hashes', []):
        if entry.get('type_name') == wanted:
            return entry['hash_string']
    raise BagError(f'no type hash for {type_name}')
