"""Configuration: the one schema shared by the command line, the node and the bag replay."""

from __future__ import annotations

from antibacklash_ros.config.fields import ConfigError, FieldSpec
from antibacklash_ros.config.loader import (
    FieldInfo,
    config_from_mapping,
    dump_ros_parameters,
    field_info,
    flatten,
    iter_fields,
    load_config,
    replace_fields,
    safe_load_yaml,
    to_mapping,
)
from antibacklash_ros.config.schema import Config

__all__ = [
    'Config',
    'ConfigError',
    'FieldInfo',
    'FieldSpec',
    'config_from_mapping',
    'dump_ros_parameters',
    'field_info',
    'flatten',
    'iter_fields',
    'load_config',
    'replace_fields',
    'safe_load_yaml',
    'to_mapping',
]
