"""Config: YAML in, one validated, fully resolved dict out. Errors name key path and file:line."""

from ilcrun.config.experiment import (builtin_configs, catalog, catalog_text, find_config, json_schema, load_config,
                                      resolve)

__all__ = ["load_config", "resolve", "json_schema", "builtin_configs", "find_config", "catalog", "catalog_text"]
