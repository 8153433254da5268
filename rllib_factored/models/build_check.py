"""A trial's model built before Ray starts, as its learner will build it, and its training step checked against
this machine's memory: a model that cannot be built, or would not fit, is refused by name before training."""

from __future__ import annotations

from rllib_factored.core import registry
from rllib_factored.models.model_config import FactoredModelConfig
from rllib_factored.models.networks import FactoredQ, critic_network, policy_network
from rllib_factored.models.nn import DEFAULT_MODE, MODES, FactoredMLP


def check_builds(config, obs_space, action_space) -> None:
    """Builds a trial's model for its env's spaces, as the learner will: the factored one's setup checks its keys;
    RLlib's own module is built too (``fcnet_hiddens: [0]`` fails there, not in the trial). A factored model whose
    training step would not fit in this machine's memory (:meth:`FactoredMLP.training_bytes` at the learner's
    batch) is refused, with what each mode would need."""
    if config.enable_rl_module_and_learner:
        spec = config.rl_module_spec
        factored = spec is not None and registry.is_factored_module(spec.module_class)
        try:
            module = config.get_rl_module_spec(spaces={"default_policy": (obs_space, action_space)}).build()
        except (IndexError, TypeError, KeyError, AssertionError, RuntimeError, NotImplementedError) as e:
            if factored:
                raise
            raise ValueError(f"model_config {dict(config.model_config)}: RLlib's module cannot be built for the env's "
                             f"spaces ({type(e).__name__}: {str(e).strip().splitlines()[0] if str(e).strip() else ''})"
                             ) from None
        if factored and not (getattr(config, "num_gpus_per_learner", 0) or 0):
            check_fits_memory(module, learner_batch(config), config.model_config.get("mode", DEFAULT_MODE))
        return
    model = registry.model_named(config.model.get("custom_model"))
    if model is None:
        return
    factored = FactoredModelConfig.from_model_config(config.model.get("custom_model_config"), model.kind)
    if model is registry.Q:
        FactoredQ(factored, obs_space, factored.component_sizes(int(action_space.n)))
    else:
        policy_network(factored, obs_space, action_space), critic_network(factored, obs_space)


def learner_batch(config) -> int:
    """The rows of one gradient step: PPO's minibatch, else the learner's train batch."""
    return int(getattr(config, "minibatch_size", None) or config.train_batch_size_per_learner)


def available_memory() -> int:
    """Bytes of memory this machine has available now (``psutil``'s, which Ray depends on)."""
    import psutil

    return int(psutil.virtual_memory().available)


def check_fits_memory(module, batch: int, mode: str) -> None:
    """The module's Factored NNs, trained at ``batch`` rows, must fit in the memory this machine has available."""
    nets = [m for m in module.modules() if isinstance(m, FactoredMLP)]
    need = sum(net.training_bytes(batch) for net in nets)
    available = available_memory()
    if not nets or need <= available:
        return

    def in_mode(other: str) -> float:
        return sum(FactoredMLP(n.graph, n.hidden_sizes, other, n.activation).training_bytes(batch) for n in nets)

    others = ", ".join(f"{other!r} {in_mode(other) / 2**30:.1f} GiB" for other in MODES if other != mode)
    raise ValueError(f"model_config mode {mode!r}: the factored model needs about {need / 2**30:.1f} GiB to train at "
                     f"batch {batch} ({max(len(n.blocks) for n in nets):,} blocks over "
                     f"{max(n.n_inputs for n in nets):,} inputs), and this machine has {available / 2**30:.1f} GiB "
                     f"available; the other modes need {others}: set model_config mode, or a smaller batch")
