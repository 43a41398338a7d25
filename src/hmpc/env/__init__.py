"""hmpc as a multi-agent environment for learning-based sensor management (issue 32; not in
the thesis): a PettingZoo ``ParallelEnv`` (:class:`~hmpc.env.parallel.HmpcParallelEnv`) and a
single-agent Gymnasium wrapper (:class:`~hmpc.env.single.HmpcGymEnv`).  Needs the optional
``[env]`` extra (pettingzoo, gymnasium).
"""

from __future__ import annotations

from typing import Any

__all__ = ["HmpcGymEnv", "HmpcParallelEnv"]


def __getattr__(name: str) -> Any:
    if name == "HmpcParallelEnv":
        from hmpc.env.parallel import HmpcParallelEnv

        return HmpcParallelEnv
    if name == "HmpcGymEnv":
        from hmpc.env.single import HmpcGymEnv

        return HmpcGymEnv
    raise AttributeError(name)
