"""A sweep's configs: Hydra composes the sweep once; each (method, task) pair is derived from it.

Hydra takes ~0.13 s a composition (most of it its own ``hydra`` node and defaults tree). A pair
differs from the sweep's composition only in its ``method`` and ``task`` groups, so
:func:`compose_pairs` rebuilds just those two group nodes the way Hydra builds them — the
``ablate_schema`` node from the ConfigStore merged with the option's YAML file at the group's
package, the root set to struct mode, then the user's overrides of that group applied by Hydra's
own override code — and splices them into the sweep's composition. Where that is not provably
Hydra's answer (see :meth:`_Groups.node`), every pair is composed by Hydra instead.
"""

from __future__ import annotations

import copy
from typing import Any, Mapping, Sequence

#: The groups a sweep varies per cell.
PAIR_GROUPS = ("method", "task")


def compose_pairs(pairs: Sequence[tuple[str, str]], overrides: Sequence[str],
                  base: Any = None, resolved: Mapping[str, Any] | None = None) -> dict[tuple[str, str], dict]:
    """Return {(method, task): the composed ``ablate`` config with ``overrides``, ``method=M`` and
    ``task=T``} (plain, resolved, plug-ins stamped), equal to Hydra composing each pair.

    ``base``: the sweep's own composition (``load_config("ablate", overrides)``, a DictConfig;
    composed here when not given); ``resolved``: ``base`` as plain containers when the caller has
    them already (``to_container(base)``; made here otherwise, never twice). Each pair is
    ``resolved`` with the pair's ``method`` and ``task`` nodes derived as the module docstring
    says. That is the pair's own composition when no value interpolates into or out of either
    group (checked on the unresolved configs) and :meth:`_Groups.node` can derive every option
    (otherwise each pair is composed by Hydra; a bad option or override then fails with Hydra's
    own one-line UserError).
    """
    from epog_cli.config import ABLATE_CONFIG, load_config, to_container

    overrides = list(overrides)
    pairs = list(pairs)
    if base is None:
        base, resolved = load_config(ABLATE_CONFIG, overrides), None
    if resolved is None:
        resolved = to_container(base)
    derived = _derive(pairs, overrides, base, resolved["llm"])
    if derived is None:
        return {(m, t): _composed(overrides, m, t) for m, t in pairs}
    by_m, by_t = derived
    return {(m, t): {**resolved, "method": copy.deepcopy(by_m[m]), "task": copy.deepcopy(by_t[t])}
            for m, t in pairs}


def _derive(pairs: list[tuple[str, str]], overrides: list[str], base: Any,
            llm: Mapping[str, Any] | None = None) -> tuple[dict, dict] | None:
    """Return ({method: its plain stamped ``method`` node}, {task: its plain ``task`` node}) for
    splicing into ``base``, or ``None`` when a pair must be composed by Hydra. ``llm``: ``base``'s
    ``llm`` section as plain containers (resolved from ``base`` when not given)."""
    from epog_cli.config import _stamp_plugins, to_container

    raw = _unresolved(base)
    if not _no_group_interpolation(raw):  # the cheap refusal first
        return None
    groups = _Groups.create(overrides, raw)
    if groups is None:
        return None
    llm = to_container(base.llm) if llm is None else llm
    out: list[dict] = []
    for group, options in zip(PAIR_GROUPS, (dict.fromkeys(m for m, _ in pairs), dict.fromkeys(t for _, t in pairs))):
        nodes = {}
        for option in options:
            node = groups.node(group, option)
            if node is None or not _no_group_interpolation({group: _unresolved(node)}):
                return None
            plain = {group: to_container(node), "llm": copy.deepcopy(llm)}
            if group == "method":
                _stamp_plugins(plain)  # method.plugin: the identity of a plug-in method, else None
            nodes[option] = plain[group]
        out.append(nodes)
    return out[0], out[1]


def _unresolved(node: Any) -> Any:
    """Return a composed node as plain Python containers with its interpolations left as written
    (``${...}`` strings), for the checks that decide whether a pair may be derived (every plain
    config a cell carries is made by ``epog_cli.config.to_container`` instead, resolved)."""
    from omegaconf import OmegaConf

    return OmegaConf.to_container(node, resolve=False)


class _Groups:
    """Derives a ``method``/``task`` group node of a sweep's composition for another option."""

    def __init__(self, schema_root: Any, overrides: dict[str, list]) -> None:
        from omegaconf import OmegaConf

        # per group, a root holding only that group's schema node: an option's YAML merges into it
        # (a copy of the whole schema per option cost ~6 ms, and the other groups are never read)
        self.schema_roots = {g: OmegaConf.create({g: schema_root[g]}) for g in PAIR_GROUPS}
        self.overrides = overrides
        self.nodes: dict[tuple[str, str], Any] = {}

    @classmethod
    def create(cls, overrides: list[str], raw: Mapping[str, Any]) -> "_Groups | None":
        """Return the deriver for ``overrides`` (the sweep's), or ``None`` when deriving cannot
        be shown equal to Hydra's composition: an override of ``hydra.*`` (it may move the config
        search path) or of a group itself, a config file that places itself elsewhere (a
        ``@package`` header) or has its own defaults list, or a primary config that sets a group.
        It also checks itself: the group nodes it derives for the sweep's own options must equal
        those of ``raw``, the sweep's composition unresolved (:func:`_unresolved`)."""
        try:
            from hydra.core.config_store import ConfigStore
            from hydra.core.override_parser.overrides_parser import OverridesParser
            from omegaconf import OmegaConf, flag_override

            from epog_cli.config import ABLATE_CONFIG, CONF_DIR

            parsed = OverridesParser.create().parse_overrides(overrides=overrides)
            mine: dict[str, list] = {g: [] for g in PAIR_GROUPS}
            for o in parsed:
                head = o.key_or_group.split(".")[0]
                if head == "hydra" or o.key_or_group in PAIR_GROUPS:
                    return None
                if head in PAIR_GROUPS:
                    mine[head].append(o)
            if not _files_stay_in_their_group(CONF_DIR):
                return None
            primary = OmegaConf.load(CONF_DIR / f"{ABLATE_CONFIG}.yaml")
            if any(g in primary for g in PAIR_GROUPS):
                return None
            choices = _default_choices(primary)
            # The root as Hydra's composition has it once the schema (the defaults list's first
            # entry, loaded from the ConfigStore as Hydra loads it) is merged in.
            schema_root = OmegaConf.create()
            with flag_override(schema_root, "no_deepcopy_set_nodes", True):
                schema_root.merge_with(ConfigStore.instance().load(f"{ABLATE_CONFIG}_schema.yaml").node)
        except Exception:  # anything unexpected: Hydra composes every pair
            return None
        groups = cls(schema_root, mine)
        for g in PAIR_GROUPS:
            own = groups.node(g, choices.get(g, ""))
            if own is None or _unresolved(own) != raw[g]:
                return None
        return groups

    def node(self, group: str, option: str) -> Any:
        """Return the ``group`` node (a DictConfig) Hydra's composition has for ``group=option``
        with the sweep's overrides, or ``None`` when the option is not a plain YAML file of the
        group (a plug-in, an unknown name) or an override fails on it (Hydra then reports it)."""
        if (group, option) not in self.nodes:
            self.nodes[(group, option)] = self._node(group, option)
        return self.nodes[(group, option)]

    def _node(self, group: str, option: str) -> Any:
        from hydra._internal.config_loader_impl import ConfigLoaderImpl
        from hydra.core.config_store import ConfigStore
        from omegaconf import DictConfig, OmegaConf, flag_override

        from epog_cli.config import CONF_DIR, _plugin_names

        path = CONF_DIR / group / f"{option}.yaml"
        if (not option or "/" in option or not path.is_file() or option in _plugin_names(group)
                or f"{option}.yaml" in (ConfigStore.instance().repo.get(group) or {})):
            return None
        try:
            loaded = OmegaConf.load(path)  # as Hydra's FileConfigSource reads a config file
            if not isinstance(loaded, DictConfig) or "defaults" in loaded:
                return None
            root = copy.deepcopy(self.schema_roots[group])
            with flag_override(root, "no_deepcopy_set_nodes", True):  # as _compose_config_from_defaults_list
                embedded = OmegaConf.create()  # at the group's package, as _embed_result_config
                OmegaConf.update(embedded, group, loaded, merge=False)
                root.merge_with(embedded)
            OmegaConf.set_struct(root, True)  # as _load_configuration_impl, then the overrides
            ConfigLoaderImpl._apply_overrides_to_config(self.overrides[group], root)
            return root[group]
        except Exception:  # Hydra composes the pair and reports the problem its own way
            return None


def _files_stay_in_their_group(conf_dir: Any) -> bool:
    """Return whether no group config file under ``conf_dir`` has a Hydra header (``# @package``
    puts it elsewhere) or a defaults list of its own (a line ``defaults:``)."""
    from hydra.plugins.config_source import ConfigSource

    for path in conf_dir.glob("*/*.yaml"):
        text = path.read_text(encoding="utf-8")
        if ConfigSource._get_header_dict(text[:512]) != {"package": None}:
            return False
        if any(line.startswith("defaults") for line in text.splitlines()):
            return False
    return True


def _default_choices(primary: Any) -> dict[str, str]:
    """Return {group: option} of a primary config's defaults list (``- group: option`` entries)."""
    out: dict[str, str] = {}
    for entry in primary.get("defaults", []) or []:
        if hasattr(entry, "items"):
            for k, v in entry.items():
                out[str(k)] = str(v)
    return out


def _composed(overrides: Sequence[str], method: str, task: str) -> dict:
    """Return the resolved plain ``ablate`` config Hydra composes with ``overrides``, ``method=``
    and ``task=``."""
    from epog_cli.config import ABLATE_CONFIG, load_config, to_container

    return to_container(load_config(ABLATE_CONFIG, [*overrides, f"method={method}", f"task={task}"]))


def _no_group_interpolation(raw: Any, inside: str | None = None) -> bool:
    """Return whether the unresolved config ``raw`` has no interpolation inside its ``method`` or
    ``task`` group and none elsewhere that names them (or is relative)."""
    if isinstance(raw, Mapping):
        return all(_no_group_interpolation(v, inside or (k if k in PAIR_GROUPS else None))
                   for k, v in raw.items())
    if isinstance(raw, list):
        return all(_no_group_interpolation(v, inside) for v in raw)
    if isinstance(raw, str) and "${" in raw:
        return inside is None and "${." not in raw and not any(g in raw for g in PAIR_GROUPS)
    return True
