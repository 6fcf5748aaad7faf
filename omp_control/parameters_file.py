"""
A parameters file's YAML, read as rcl reads it: what every node checks before rcl does.

``ParametersLoader`` is the YAML loader of a ROS 2 parameters file and ``read_yaml`` reads a
file with a loader, each error a ConfigError naming the field. Kept apart from
omp_control.config so that a node that only checks its files (a servo, the compass) does not
import the paths, the laws and the controller that config builds a run from.
"""

from __future__ import annotations

from pathlib import Path
import re

from omp_control.errors import ConfigError
import yaml


class ParametersLoader(yaml.SafeLoader):
    """
    YAML as rcl reads a parameters file: 1e-1 and 1.0e12 are numbers, not strings.

    PyYAML's safe loader follows YAML 1.1, whose floats need a dot and a signed exponent; rcl
    takes any scalar that parses as a double. Integers stay integers.
    """


_FLOAT = 'tag:yaml.org,2002:float'
ParametersLoader.yaml_implicit_resolvers = {
    first: [r for r in resolvers if r[0] != _FLOAT]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()}
ParametersLoader.add_implicit_resolver(_FLOAT, re.compile(r"""^(?:
      [-+]?(?:[0-9][0-9_]*)?\.[0-9_]*(?:[eE][-+]?[0-9]+)?
    | [-+]?[0-9][0-9_]*[eE][-+]?[0-9]+
    | [-+]?\.(?:inf|Inf|INF)
    | \.(?:nan|NaN|NAN))$""", re.X), list('-+0123456789.'))


def read_yaml(path: str | Path, field: str, loader=yaml.SafeLoader):
    """Return the parsed YAML file ``path``, or a ConfigError naming ``field`` and the cause."""
    try:
        text = Path(path).read_text(encoding='utf-8')
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(
            field, f'cannot read {path}: {getattr(err, "strerror", None) or err}') from None
    try:
        return yaml.load(text, Loader=loader)
    except yaml.YAMLError as err:
        raise ConfigError(
            field, f'{path} is not valid YAML: {str(err).splitlines()[0]}') from None
