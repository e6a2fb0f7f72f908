"""Strict keys in model files: an unknown key is refused, naming it and the nearest known one."""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Mapping
from typing import Any

from moto_vib_ros.errors import MotoVibError


def did_you_mean(key: Any, known: Iterable[str]) -> str:
    """`` (did you mean 'damping'?)`` for a near miss (spelling or letter case), else ``''``."""
    options = list(known)
    same = [k for k in options if k.lower() == str(key).lower()]
    close = same or difflib.get_close_matches(str(key), options, n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def unknown_key(mapping: Mapping[str, Any], known: Iterable[str]) -> str | None:
    """The first key of ``mapping`` that is not in ``known`` (None when all are known)."""
    allowed = set(known)
    return next((k for k in mapping if k not in allowed), None)


MAX_YAML_BYTES = 10 * 2**20  # a model file or mapping is a few kB
MAX_YAML_DEPTH = 64
MAX_YAML_NODES = 100_000  # after expanding aliases: a model is a few hundred


class YamlLimitError(MotoVibError):
    """A YAML text beyond what a model file or mapping needs (size, nesting, expanded aliases)."""


def _strict_loader() -> Any:
    """A SafeLoader that refuses a key given twice in one mapping and reads every float YAML 1.2 and
    users write (``6e4``, ``1e-30``: PyYAML's YAML 1.1 rule wants a dot and a signed exponent)."""
    import re

    import yaml

    class StrictLoader(yaml.SafeLoader):
        def construct_mapping(self, node: Any, deep: bool = False) -> Any:
            seen: dict[Any, Any] = {}
            for key_node, _ in node.value:
                key = self.construct_object(key_node, deep=True)
                if key in seen:
                    raise yaml.constructor.ConstructorError(
                        None, None, f"key {key!r} given twice (line {seen[key] + 1} and line "
                        f"{key_node.start_mark.line + 1}); expected each key once", key_node.start_mark)
                seen[key] = key_node.start_mark.line
            return super().construct_mapping(node, deep)

    StrictLoader.yaml_implicit_resolvers = {k: list(v) for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()}
    float_re = re.compile(r"^[-+]?(?:\.[0-9]+|[0-9][0-9_]*(?:\.[0-9_]*)?)(?:[eE][-+]?[0-9]+)?$"
                          r"|^[-+]?\.(?:inf|Inf|INF)$|^\.(?:nan|NaN|NAN)$")
    for first in "-+0123456789.":
        resolvers = StrictLoader.yaml_implicit_resolvers.setdefault(first, [])
        resolvers.insert(0, ("tag:yaml.org,2002:float", float_re))
        # an integer stays an integer: the int rule (no dot, no exponent) is tried first
        ints = [r for r in resolvers if r[0] == "tag:yaml.org,2002:int"]
        for r in ints:
            resolvers.remove(r)
            resolvers.insert(0, r)
    return StrictLoader


_StrictLoader = _strict_loader()


def load_yaml_limited(text: str, source: str) -> Any:
    """``yaml.safe_load`` of a text checked first, event by event, for its size, nesting and the number of
    nodes its aliases would expand to (a 'billion laughs' file or 100 000 nested brackets is refused at
    once, in a short message)."""
    import yaml

    if len(text) > MAX_YAML_BYTES:
        raise YamlLimitError(f"{source}: {len(text)} characters; expected a YAML file under {MAX_YAML_BYTES} bytes")
    sizes: dict[str, int] = {}  # anchor -> expanded node count
    stack: list[tuple[str | None, int]] = [(None, 0)]  # (anchor of the open collection, nodes in it so far)
    try:
        for event in yaml.parse(text, Loader=yaml.SafeLoader):
            if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
                stack.append((event.anchor, 1))
                if len(stack) > MAX_YAML_DEPTH:
                    raise YamlLimitError(f"{source}: nested deeper than {MAX_YAML_DEPTH} levels; expected a model "
                                         "file or mapping")
                continue
            if isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
                anchor, n = stack.pop()
                if anchor is not None:
                    sizes[anchor] = n
            elif isinstance(event, yaml.ScalarEvent):
                n = 1
                if event.anchor is not None:
                    sizes[event.anchor] = 1
            elif isinstance(event, yaml.AliasEvent):
                n = sizes.get(event.anchor, 1)
            else:
                continue
            anchor, count = stack[-1]
            stack[-1] = (anchor, count + n)
            if count + n > MAX_YAML_NODES:
                raise YamlLimitError(f"{source}: expands to more than {MAX_YAML_NODES} YAML nodes (aliases of "
                                     "aliases?); expected a model file or mapping")
        return yaml.load(text, Loader=_StrictLoader)  # a SafeLoader subclass
    except yaml.YAMLError as exc:
        raise YamlLimitError(f"{source}: not valid YAML ({short(str(exc).splitlines()[0], 200, raw=True)})") from None


def short(value: Any, limit: int = 120, raw: bool = False) -> str:
    """``repr(value)`` (the text itself with ``raw``) cut to ``limit`` characters: an error message never
    carries a whole file."""
    text = value if raw and isinstance(value, str) else repr(value)
    return text if len(text) <= limit else text[: limit - 5] + "[...]"
