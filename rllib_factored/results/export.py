"""``rllib export``: a trained factored policy as a file that runs without RLlib or this library.

    rllib export CHECKPOINT [--onnx policy.onnx] [--pt2 policy.pt2] [--policy ID]

It takes the checkpoint's module (the learner's weights, which ``rllib evaluate`` plays) and writes the network
that acts, for a batch of observations of any size:

- PPO: its policy network, ``obs -> action_dist_inputs``: each action component's logits, or a Box action's means
  and log-stds, as RLlib's action distribution reads them;
- DQN and FastDQN: the greedy action and the Q values it is taken from, ``obs -> (actions, q_values)``, the
  action kept to the env's ``max-nondef-actions`` as in training.

``--onnx`` goes through torch.onnx's exporter (torch.export underneath; ``pip install 'rllib-factored[export]'``
for onnx and onnxscript, onnxruntime to run it), ``--pt2`` is torch.export's ExportedProgram (``torch.export.load``).
The observations are the module's inputs: what the env-to-module connectors give it. ``ant.yaml``'s MeanStdFilter
normalises them first, and its statistics are in the checkpoint's ``env_runner`` state, not in the file.
A multi-agent checkpoint holds a module per policy: ``--policy ID`` exports one (a command per policy).
TorchScript is not offered: torch 2.13 deprecates ``torch.jit.script`` for ``torch.export``.
"""

from __future__ import annotations

from pathlib import Path

import torch

from rllib_factored.core.outputs import check_file
from rllib_factored.results import checkpoints

#: A new-stack checkpoint's modules, as the learner saved them: ``default_policy`` single-agent, else one per policy.
MODULES = Path("learner_group") / "learner" / "rl_module"
MODULE = MODULES / "default_policy"


class ActingNetwork(torch.nn.Module):
    """The part of a factored module that acts: PPO's policy network, or DQN's Q and its greedy action."""

    def __init__(self, module):
        super().__init__()
        self.module = module
        self.dqn = hasattr(module, "action_values")
        self.output_names = ["actions", "q_values"] if self.dqn else ["action_dist_inputs"]

    def forward(self, obs: torch.Tensor):
        if not self.dqn:
            return self.module.pi(obs)
        q = self.module.q(obs)
        values = self.module.action_values
        return (values.greedy(q) if values is not None else q.argmax(-1)), q


def load_module(checkpoint, policy: str | None = None):
    """The factored module of a checkpoint ``rllib train`` wrote (a ``checkpoint_*`` or a trial folder), in eval
    mode: its only one, or of a multi-agent checkpoint the ``policy`` named; a ValueError says why a checkpoint has
    none to export."""
    from ray.rllib.core.rl_module.rl_module import RLModule

    from rllib_factored.core import registry

    path = checkpoints.check_readable(checkpoint)
    policies = sorted(p.name for p in (path / MODULES).iterdir() if p.is_dir()) if (path / MODULES).is_dir() else []
    if not policies:
        kind = "FactoredMCTS's search" if (path / "factored_mcts.pt").is_file() else "an old-stack policy"
        raise ValueError(f"checkpoint {str(path)!r} holds {kind}, not a new-stack module at {MODULE}: rllib export "
                         f"writes PPO's, DQN's and FastDQN's factored modules")
    if policy is None and policies != ["default_policy"]:
        raise ValueError(f"checkpoint {str(path)!r} holds a multi-agent module, a module per policy {policies}: "
                         f"give --policy ID to export one")
    if policy is not None and policy not in policies:
        raise ValueError(f"--policy {policy!r}: checkpoint {str(path)!r} holds the policies {policies}")
    module = RLModule.from_checkpoint(path / MODULES / (policy or "default_policy"))
    if not registry.is_factored_module(type(module)):
        raise ValueError(f"checkpoint {str(path)!r} holds RLlib's own {type(module).__name__}, not a factored "
                         f"module; RLlib's modules export with torch.onnx.export(module, ...) themselves")
    return module.eval()


def export(checkpoint, onnx: Path | None = None, pt2: Path | None = None, policy: str | None = None) -> list[Path]:
    """Writes the checkpoint's acting network (of ``policy``, in a multi-agent checkpoint) to the files asked for;
    returns them."""
    if onnx is None and pt2 is None:
        raise ValueError("rllib export needs --onnx FILE or --pt2 FILE (or both)")
    for flag, path in (("--onnx", onnx), ("--pt2", pt2)):
        if path is not None:
            check_file(path, flag)
    if onnx is not None:
        try:
            import onnx as _onnx  # noqa: F401
            import onnxscript  # noqa: F401
        except ImportError:
            raise ValueError("rllib export --onnx needs onnx and onnxscript: pip install 'rllib-factored[export]'") \
                from None
    network = ActingNetwork(load_module(checkpoint, policy))
    obs = torch.as_tensor(network.module.observation_space.sample(), dtype=torch.float32).reshape(1, -1)
    example = obs.repeat(2, 1)  # a batch of 2: the exporter treats a size-1 dim as fixed
    batch = torch.export.Dim("batch")
    written = []
    if pt2 is not None:
        program = torch.export.export(network, (example,), dynamic_shapes=({0: batch},))
        torch.export.save(program, str(pt2))
        written.append(Path(pt2))
    if onnx is not None:
        torch.onnx.export(network, (example,), str(onnx), input_names=["obs"], output_names=network.output_names,
                          dynamic_shapes=({0: batch},), dynamo=True, verbose=False)
        written.append(Path(onnx))
    return written


HELP = "write a checkpoint's acting network as ONNX or a torch.export program"


def add_arguments(parser) -> None:
    parser.add_argument("checkpoint", help="a checkpoint_* folder, or a trial folder (its latest checkpoint)")
    parser.add_argument("--onnx", type=Path, help="write it here as ONNX (pip install 'rllib-factored[export]')")
    parser.add_argument("--pt2", type=Path, help="write it here as a torch.export program (torch.export.load)")
    parser.add_argument("--policy", help="the policy to export, of a multi-agent checkpoint's (a module per policy)")


def run(args) -> int:
    """``rllib export``: PPO's policy network, DQN's greedy action."""
    for path in export(args.checkpoint, onnx=args.onnx, pt2=args.pt2, policy=args.policy):
        print(f"wrote {path}", flush=True)
    return 0
