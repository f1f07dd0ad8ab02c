"""Read, override and flatten configurations.

A configuration file is YAML. It is either the plain mapping of sections or a
ROS 2 parameter file (``<node name or /**>: ros__parameters: {sections}``), so
that one file serves the command line, the bag replay and ``--params-file``.
"""

from __future__ import annotations

import dataclasses
import re
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from antibacklash_ros.config.fields import ConfigError, FieldSpec, check_value, spec_of
from antibacklash_ros.config.schema import Config, check_consistency

if TYPE_CHECKING:
    from collections.abc import Iterable, Iterator, Mapping


@dataclasses.dataclass(frozen=True)
class FieldInfo:
    """One leaf field of the schema.

    Attributes:
        name: Dotted name, e.g. ``stiffness.pinion_pinion.mean``.
        spec: What the field accepts.
        kind: Python type of its values (float, int, bool, str, tuple).
        default: Default value.
    """

    name: str
    spec: FieldSpec
    kind: type
    default: Any


def _kind(value: Any) -> type:
    for kind in (bool, int, float, str, tuple):
        if isinstance(value, kind):
            return kind
    raise TypeError(f'unsupported default {value!r}')


def iter_fields(obj: Any = None, prefix: str = '') -> Iterator[FieldInfo]:
    """Yield every leaf field of a configuration, depth first.

    Args:
        obj: A configuration (section); the defaults when None.
        prefix: Dotted prefix of ``obj``.

    Yields:
        One :class:`FieldInfo` per leaf, with the value of ``obj`` as default.
    """
    obj = Config() if obj is None else obj
    for fld in dataclasses.fields(obj):
        value = getattr(obj, fld.name)
        name = f'{prefix}{fld.name}'
        if dataclasses.is_dataclass(value):
            yield from iter_fields(value, f'{name}.')
        else:
            yield FieldInfo(name, spec_of(fld), _kind(value), value)


def field_info(name: str) -> FieldInfo:
    """Return the :class:`FieldInfo` of a dotted name.

    Raises:
        ConfigError: When there is no such field.
    """
    for info in iter_fields():
        if info.name == name:
            return info
    raise ConfigError(f'{name}: no such configuration field')


def _build(defaults: Any, data: Mapping[str, Any], prefix: str) -> Any:
    cls = type(defaults)
    if not isinstance(data, dict):
        raise ConfigError(f'{prefix.rstrip(".") or "configuration"}: expected a mapping, got {data!r}')
    known = {fld.name: fld for fld in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise ConfigError(
            f'{prefix}{unknown[0]}: unknown field (known: {", ".join(sorted(known))})'
        )
    kwargs: dict[str, Any] = {}
    for name, value in data.items():
        default = getattr(defaults, name)
        if dataclasses.is_dataclass(default):
            kwargs[name] = _build(default, value, f'{prefix}{name}.')
        else:
            kwargs[name] = check_value(f'{prefix}{name}', value, spec_of(known[name]), _kind(default))
    return dataclasses.replace(defaults, **kwargs)


NODE_NAME = 'antibacklash_twin'
"""The twin node's name: the sections of a ROS 2 parameter file that are its own."""

ROS_OWN_PARAMETERS = frozenset({'use_sim_time', 'start_type_description_service'})
"""Parameters rclpy declares on every node: taken by the node, no concern of the model (a
parameter file read as a configuration skips them); everything else is a configuration field."""


def _is_parameter_file(data: Any) -> bool:
    return isinstance(data, dict) and bool(data) and all(
        isinstance(v, dict) and set(v) == {'ros__parameters'} for v in data.values())


def _for_the_twin(section: str) -> bool:
    """A parameter-file section that rcl applies to the twin (any namespace): ``/**``,
    ``/**/antibacklash_twin``, ``antibacklash_twin``, ``/ns/antibacklash_twin``, ``/ns/*``."""
    last = str(section).rstrip('/').rsplit('/', 1)[-1]
    return last in (NODE_NAME, '*', '**')


def _unwrap(data: Any) -> Any:
    """The parameters of a ROS 2 parameter file ``{node: {ros__parameters: ...}, ...}`` as rcl
    gives them to the twin: the sections for it (:func:`_for_the_twin`) merged in file order,
    the later winning; those of other nodes ignored; rclpy's own parameters dropped. Any other
    mapping is returned as it is.

    Raises:
        ConfigError: For a parameter file with no section for the twin.
    """
    if not _is_parameter_file(data):
        return data
    sections = [name for name in data if _for_the_twin(name)]
    if not sections:
        raise ConfigError(f'a ROS 2 parameter file with no section for {NODE_NAME} (it has '
                          f'{", ".join(map(str, data))}; use /** or {NODE_NAME})')
    out: dict[str, Any] = {}
    for name in sections:
        params = data[name]['ros__parameters'] or {}
        if not isinstance(params, dict):
            raise ConfigError(f'{name}: ros__parameters must be a mapping')
        out = _merge(out, _nest({k: v for k, v in params.items() if k not in ROS_OWN_PARAMETERS}))
    return out


def _nest(flat: Mapping[str, Any]) -> dict[str, Any]:
    """Turn ``{'a.b': 1}`` into ``{'a': {'b': 1}}``, merging with nested keys."""
    out: dict[str, Any] = {}
    for key, value in flat.items():
        parts = str(key).split('.')
        node = out
        for part in parts[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ConfigError(f'{key}: {part} is a value, not a section')
        if isinstance(value, dict):
            node.setdefault(parts[-1], {}).update(_nest(value))
        else:
            node[parts[-1]] = value
    return out


def config_from_mapping(data: Mapping[str, Any] | None) -> Config:
    """Build and validate a configuration from nested or dotted mappings.

    Args:
        data: Sections as read from YAML (missing fields take their defaults).

    Returns:
        The validated configuration.

    Raises:
        ConfigError: Naming the first bad field, its value and what is allowed.
    """
    config = _build(Config(), _nest(_unwrap(data or {})), '')
    check_consistency(config)
    return config


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader with YAML 1.2's floats: ``1e-6`` and ``3E+5`` are numbers (YAML 1.1,
    which PyYAML follows, wants a dot and reads them as text), as rcl reads a ROS 2 parameter
    file, so one file means the same to the node and to the command line. A key given twice in
    one mapping is an error (YAML 1.2 forbids it; PyYAML kept the last silently)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: set[Any] = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f'key {key!r} given twice in one mapping', key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


_INT, _FLOAT = 'tag:yaml.org,2002:int', 'tag:yaml.org,2002:float'
_OCTAL = 'tag:antibacklash,2026:octal'
# Numbers as rcl reads a parameter file (rcl_yaml_param_parser's get_value): an integer is what
# strtol(base 0) takes whole (decimal, 0x hex, and 0-led octal: 012 is 10), else a float is what
# strtod takes whole (1e-6, 08, .5, 1.) or .inf/.nan. YAML 1.1's other forms, which PyYAML reads
# and rcl does not (1:30 = 90, 1_000e-9, 0b101), are text here as there.
_Loader.yaml_implicit_resolvers = {
    first: [(tag, rx) for tag, rx in resolvers if tag not in (_INT, _FLOAT)]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_Loader.add_implicit_resolver(_OCTAL, re.compile(r'^[-+]?0[0-7]*[1-7][0-7]*$'), list('-+0'))
_Loader.add_implicit_resolver(_INT, re.compile(r'^[-+]?(?:0+|[1-9][0-9]*|0[xX][0-9a-fA-F]+)$'),
                              list('-+0123456789'))
_Loader.add_implicit_resolver(
    _FLOAT, re.compile(r'^(?:[-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?|[-+]?\.(?:inf|Inf|INF)'
                       r'|\.(?:nan|NaN|NAN))$'),
    list('-+0123456789.'),
)


def _construct_octal(loader: _Loader, node: yaml.ScalarNode) -> int:
    """A 0-led integer, octal as rcl reads it (012 is 10), said once: it is rarely meant."""
    text = loader.construct_scalar(node)
    value = int(text, 8)
    warnings.warn(f'{text} is the octal number {value}, as rcl reads a leading 0 (write {value}, or '
                  f'{int(text, 10)} for the decimal)', stacklevel=2)
    return value


_Loader.add_constructor(_OCTAL, _construct_octal)


def safe_load_yaml(text: str) -> Any:
    """Read YAML text as :func:`yaml.safe_load` does, with ``1e-6`` a number (:class:`_Loader`).

    Raises:
        yaml.YAMLError: For text that is not valid YAML.
    """
    return yaml.load(text, Loader=_Loader)  # noqa: S506 - a SafeLoader


def parse_override(text: str) -> tuple[str, Any]:
    """Split ``name=value`` and read the value as YAML (``1e-6``, ``true``, ``[0, 0.5]``).

    Raises:
        ConfigError: When there is no ``=`` or the value is not valid YAML.
    """
    name, sep, raw = text.partition('=')
    if not sep or not name.strip():
        raise ConfigError(f'--set {text!r}: expected FIELD=VALUE, e.g. stiffness.pinion_pinion.model=constant')
    try:
        value = safe_load_yaml(raw)
    except yaml.YAMLError as err:
        raise ConfigError(f'--set {text!r}: value is not valid YAML ({err})') from None
    if value is None:
        value = raw
    info = field_info(name.strip())
    if info.kind is str and not isinstance(value, str):
        value = raw
    if info.kind is float and isinstance(value, str):
        value = _float_or_text(value)
    if info.kind is tuple and isinstance(value, list):
        # list items given as text that strtod reads (inf, nan)
        value = [_float_or_text(v) if isinstance(v, str) else v for v in value]
    return info.name, value


def _float_or_text(text: str) -> float | str:
    """A number where strtod (rcl) reads one whole (``inf``, ``nan`` too), else the text: Python's
    float also takes ``1_000e-9``, which rcl keeps as text."""
    if '_' in text:
        return text
    try:
        return float(text)
    except ValueError:
        return text


def read_yaml(path: str | Path) -> dict[str, Any]:
    """Read a configuration file as a mapping.

    Raises:
        ConfigError: When the file is missing, unreadable or not a YAML mapping.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding='utf-8')
    except OSError as err:
        raise ConfigError(f'{path}: cannot read configuration ({err.strerror})') from None
    try:
        data = safe_load_yaml(text)
    except yaml.YAMLError as err:
        raise ConfigError(f'{path}: not valid YAML ({" ".join(str(err).split())})') from None
    try:
        data = _unwrap(data if data is not None else {})
    except ConfigError as err:
        raise ConfigError(f'{path}: {err}') from None
    if not isinstance(data, dict):
        raise ConfigError(f'{path}: expected a mapping of sections at the top level')
    base = path.parent
    # Relative data files (stiffness tables, tooth errors) are relative to the configuration file.
    for section, key in (('stiffness.pinion_pinion', 'table_file'), ('stiffness.rack_pinion', 'table_file'),
                         ('errors', 'spacing_file')):
        node = _nest(data)
        for part in section.split('.'):
            node = node.get(part, {}) if isinstance(node, dict) else {}
        name = node.get(key) if isinstance(node, dict) else None
        if isinstance(name, str) and name and not Path(name).is_absolute():
            data = _nest(data)
            target = data
            for part in section.split('.'):
                target = target[part]
            target[key] = str(base / name)
    return data


def load_config(path: str | Path | None = None, overrides: Iterable[str] = ()) -> Config:
    """Load a configuration file and apply ``FIELD=VALUE`` overrides.

    Args:
        path: YAML file (plain or ROS 2 parameter file); None for the defaults.
        overrides: Texts like ``stiffness.pinion_pinion.model=constant``.

    Returns:
        The validated configuration.

    Raises:
        ConfigError: For a missing file or any bad field.
    """
    data = _nest(read_yaml(path)) if path is not None else {}
    flat = dict(parse_override(text) for text in overrides)
    return config_from_mapping(_merge(data, _nest(flat)))


def _merge(base: dict[str, Any], extra: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in extra.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out


def replace_fields(config: Config, values: Mapping[str, Any]) -> Config:
    """Return a copy of ``config`` with dotted fields replaced, validated.

    Raises:
        ConfigError: Naming the first bad field.
    """
    # Only the given fields are checked and set (the rest of a configuration is valid already),
    # then the whole is checked for consistency: 10-20 us where rebuilding it all took 0.6 ms,
    # which was a minute of silence before a map of 10^5 points.
    updated = _build(config, _nest(dict(values)), '')
    check_consistency(updated)
    return updated


def to_mapping(config: Any) -> dict[str, Any]:
    """Return a configuration as nested plain mappings (lists for tuples)."""
    out: dict[str, Any] = {}
    for fld in dataclasses.fields(config):
        value = getattr(config, fld.name)
        if dataclasses.is_dataclass(value):
            out[fld.name] = to_mapping(value)
        elif isinstance(value, tuple):
            out[fld.name] = list(value)
        else:
            out[fld.name] = value
    return out


def flatten(config: Config) -> dict[str, Any]:
    """Return ``{dotted name: value}`` for every leaf (ROS parameter names)."""
    return {info.name: info.default for info in iter_fields(config)}


def dump_ros_parameters(config: Config, node: str = '/**') -> str:
    """Return the configuration as a commented ROS 2 parameter file (YAML text).

    Each value is followed by a comment with its unit and description.
    """
    lines = [f'{node}:', '  ros__parameters:']
    section: list[str] = []
    for info in iter_fields(config):
        parts = info.name.split('.')
        common = 0
        while common < min(len(section), len(parts) - 1) and section[common] == parts[common]:
            common += 1
        for depth in range(common, len(parts) - 1):
            lines.append('    ' + '  ' * depth + f'{parts[depth]}:')
        section = parts[:-1]
        value = info.default
        text = yaml.safe_dump(list(value) if isinstance(value, tuple) else value,
                              default_flow_style=True).strip()
        text = text.removesuffix('\n...').strip()
        unit = '' if info.spec.unit in ('', 'bool', 'text') else f'[{info.spec.unit}] '
        pad = '    ' + '  ' * (len(parts) - 1)
        lines.append(f'{pad}{parts[-1]}: {text}  # {unit}{info.spec.description}')
    return '\n'.join(lines) + '\n'

