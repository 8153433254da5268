"""One mechanism for this library's config dicts: a frozen dataclass whose fields carry their check and doc.

``model_config`` (:class:`rllib_factored.models.model_config.FactoredModelConfig`) and FactoredMCTS's config
(:class:`rllib_factored.algorithms.factored_mcts.MCTSConfig`) are both such dataclasses. :func:`read` turns a plain dict
into one: an unknown key is an error naming it (with the nearest known key), a renamed key names its new
name, and every value goes through its field's check, whose error names the key. :func:`reference` renders
the keys, defaults and docs as the Markdown table of ``docs/reference.md``, so each key is documented once.
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import math
from typing import Any, Callable, Iterable, Mapping

import yaml


def key(default: Any = None, check: Callable[[str, Any], Any] | None = None, doc: str = "",
        factory: Callable[[], Any] | None = None) -> Any:
    """A dataclass field with ``check(name, value) -> value`` (converts or raises ValueError) and a doc line."""
    metadata = {"check": check, "doc": doc}
    if factory is not None:
        return dataclasses.field(default_factory=factory, metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


def check_keys(cls, mapping: Mapping, where: str, extra: Iterable[str] = ()) -> None:
    """Raises a ValueError naming the keys of ``mapping`` that ``cls`` does not have (``extra`` are allowed too)."""
    fields = {f.name for f in dataclasses.fields(cls)}
    renamed = getattr(cls, "RENAMED", {})
    for old, (new, why) in renamed.items():
        if old in mapping:
            raise ValueError(f"{where} key {old!r} is now {new!r} ({why})")
    unknown = sorted(k for k in mapping if k not in fields and k not in set(extra))
    if unknown:
        hints = [m for k in unknown for m in difflib.get_close_matches(k, sorted(fields), n=1)]
        hint = f"; did you mean {hints[0]!r}?" if len(unknown) == 1 and hints else ""
        raise ValueError(f"{where}: unknown key(s) {unknown}{hint} The keys are {sorted(fields)}")


def read(cls, mapping: Mapping | None, where: str, extra: Iterable[str] = ()):
    """``cls(**mapping)`` with every key known and every value checked; ``extra`` keys are skipped."""
    mapping = dict(mapping or {})
    extra = set(extra)
    check_keys(cls, mapping, where, extra)
    values = {}
    for f in dataclasses.fields(cls):
        if f.name in mapping:
            check = f.metadata.get("check")
            values[f.name] = check(f"{where} {f.name!r}", mapping[f.name]) if check else mapping[f.name]
    return cls(**values)


def reference(cls) -> str:
    """The keys of ``cls`` as a Markdown table: key, default, meaning."""
    rows = ["| key | default | meaning |", "|---|---|---|"]
    for f in dataclasses.fields(cls):
        default = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
        shown = "—" if default is None else f"`{_plain(default)}`"
        rows.append(f"| `{f.name}` | {shown} | {f.metadata.get('doc', '')} |")
    return "\n".join(rows)


def _plain(value):
    if isinstance(value, tuple):
        return list(value)
    if isinstance(value, bool):
        return str(value).lower()
    return value


def is_search(value) -> bool:
    """A Tune search in a config written as data (``{grid_search: [...]}``): its values are checked per trial."""
    return isinstance(value, Mapping) and "grid_search" in value


#: Sampled searches in a config written as data (``lr: {loguniform: [1e-5, 1e-3]}``), Tune's own distributions:
#: the name -> how it is checked on the driver (its check points) before Tune samples it
SAMPLERS = ("uniform", "loguniform", "randint", "choice")


def is_sampled(value) -> bool:
    """A sampled search (:data:`SAMPLERS`): ``{uniform|loguniform|randint: [low, high]}`` or ``{choice: [...]}``."""
    return isinstance(value, Mapping) and len(value) == 1 and next(iter(value)) in SAMPLERS


def sampled_domain(value, where: str):
    """Tune's distribution for a sampled search, its arguments checked: a ValueError naming ``where``."""
    from ray import tune

    (kind, args), = value.items()
    if kind == "choice":
        if not isinstance(args, list) or not args:
            raise ValueError(f"{where}: {{choice: [...]}} needs a non-empty list of values, got {args!r}")
        return tune.choice(args)
    if (not isinstance(args, list) or len(args) != 2
            or not all(isinstance(a, (int, float)) and not isinstance(a, bool) and math.isfinite(a) for a in args)
            or args[0] >= args[1]):
        raise ValueError(f"{where}: {{{kind}: [low, high]}} needs two finite numbers, low below high, got {args!r}")
    if kind == "loguniform" and args[0] <= 0:
        raise ValueError(f"{where}: {{loguniform: [low, high]}} needs low > 0, got {args!r}")
    if kind == "randint" and not all(isinstance(a, int) for a in args):
        raise ValueError(f"{where}: {{randint: [low, high]}} needs ints (high excluded), got {args!r}")
    return getattr(tune, kind)(*args)


def check_points(value, where: str) -> list:
    """The values of a sampled search that the driver checks each trial at: both ends of a range (randint's
    high is excluded), every choice."""
    sampled_domain(value, where)
    (kind, args), = value.items()
    return list(args) if kind == "choice" else [args[0], args[1] - 1 if kind == "randint" else args[1]]


def with_domains(spec, path=()):
    """``spec`` with each sampled search replaced by Tune's distribution, as Tune's param_space takes it."""
    if is_sampled(spec):
        return sampled_domain(spec, "config " + ".".join(map(str, path)))
    if isinstance(spec, Mapping):
        return {key: with_domains(value, (*path, key)) for key, value in spec.items()}
    return spec


def contains_sampled(value) -> bool:
    """Whether a (nested) config holds a sampled search anywhere."""
    return is_sampled(value) or (isinstance(value, Mapping) and any(contains_sampled(v) for v in value.values()))


def refuse_nested_sampled(key: str, value, where: str) -> None:
    """A sampled search inside a mapping (model_config, env_config, ...) is refused: Tune samples it, but the
    driver's checks and the factored model's graphs are resolved per key; grid_search works there."""
    if isinstance(value, Mapping) and not is_sampled(value) and contains_sampled(value):
        raise ValueError(f"{where}: config {key!r} holds a sampled search ({list(SAMPLERS)}) inside it; sampled "
                         f"searches are for top-level config keys (lr, gamma, ...), grid_search works anywhere")


def contains_search(value) -> bool:
    """Whether a (nested) config holds a Tune search anywhere."""
    return is_search(value) or (isinstance(value, Mapping) and any(contains_search(v) for v in value.values()))


# ---------------------------------------------------------------------------------------------------- checks
def positive_int(name: str, value):
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{name} must be a positive int, got {value!r}")
    return value


def non_negative_int(name: str, value):
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ValueError(f"{name} must be an int >= 0, got {value!r}")
    return value


def positive_number(name: str, value):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value < math.inf:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return float(value)


def discount(name: str, value):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 <= value <= 1:
        raise ValueError(f"{name} must be a number in [0, 1], got {value!r}")
    return float(value)


def boolean(name: str, value):
    if not isinstance(value, bool):
        raise ValueError(f"{name} must be true or false, got {value!r}")
    return value


def sizes(name: str, value, allow_empty: bool = False):
    """A (non-empty, unless ``allow_empty``) list of positive ints, as a tuple; nothing is coerced."""
    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, Iterable):
        raise ValueError(f"{name} must be a list of positive ints, got {value!r}")
    value = tuple(value)
    if not all(isinstance(h, int) and not isinstance(h, bool) and h > 0 for h in value) or not (value or allow_empty):
        raise ValueError(f"{name} must be a list of positive ints, got {list(value)}")
    return value


def one_of(*choices) -> Callable[[str, Any], Any]:
    def check(name: str, value):
        if value not in choices:
            raise ValueError(f"{name} must be one of {list(choices)}, got {value!r}")
        return value
    return check


def mapping(name: str, value):
    if not isinstance(value, Mapping):
        raise ValueError(f"{name} must be a dict, got {value!r}")
    return dict(value)


def text(name: str, value):
    if not isinstance(value, str) or not value:
        raise ValueError(f"{name} must be a non-empty string, got {value!r}")
    return value


def json_object(name: str, text: str | None) -> dict:
    """A command-line flag's JSON object (``--config '{...}'``); not given: ``{}``. A key given twice in one object
    is an error, as in a YAML file, not the last one winning."""
    if text is None:
        return {}

    def unique(pairs):
        keys = [k for k, _ in pairs]
        twice = sorted({k for k in keys if keys.count(k) > 1})
        if twice:
            raise ValueError(f"{name}: key {twice[0]!r} is given twice in one object")
        return dict(pairs)

    try:
        value = json.loads(text, object_pairs_hook=unique)
    except json.JSONDecodeError as e:
        raise ValueError(f"{name} is not valid JSON ({e.msg} at character {e.pos}): {text!r}") from None
    if not isinstance(value, dict):
        raise ValueError(f"{name} must be a JSON object, got {text!r}")
    return value


#: The largest YAML file read (a tuned example, a graph file): PyYAML takes about 60 times a file's size in memory
#: and minutes for tens of MB, and the largest file this project writes (a graph of SysAdmin-10) is 40 KB.
MAX_YAML_BYTES = 16 * 2 ** 20


class _UniqueKeyLoader(yaml.SafeLoader):
    """``yaml.safe_load``'s loader, but a key given twice in one mapping is an error, not the last one winning.
    A merge key (``<<: *base``) still merges, and the mapping's own keys override what it merges."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue
            key = self.construct_object(key_node, deep=deep)
            try:
                twice = key in seen
            except TypeError:  # an unhashable key (a list): SafeLoader's own error below names it
                continue
            if twice:
                raise yaml.constructor.ConstructorError(
                    None, None, f"key {key!r} is given twice in one mapping", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def load_yaml(path, what: str):
    """A YAML file's data, read as ``yaml.safe_load`` reads it but refusing duplicate keys; ``what`` names the
    file in every error (a missing file, one over :data:`MAX_YAML_BYTES`, invalid YAML)."""
    from pathlib import Path

    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{what} {str(path)!r} does not exist")
    size = path.stat().st_size
    if size > MAX_YAML_BYTES:
        raise ValueError(f"{what} {str(path)!r} is {size / 2 ** 20:.0f} MB: reading it would take about "
                         f"{60 * size / 2 ** 30:.1f} GB and minutes; the most this reads is "
                         f"{MAX_YAML_BYTES // 2 ** 20} MB")
    try:
        return yaml.load(path.read_text(), Loader=_UniqueKeyLoader)
    except yaml.YAMLError as e:
        raise ValueError(f"{what} {str(path)!r} is not valid YAML: {' '.join(str(e).split())}") from None
