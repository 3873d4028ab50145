"""A vectorised env that spreads its copies over a few processes, several copies each.

SB3's ``SubprocVecEnv`` gives every copy its own process: on the 2-core machine 8 copies mean
8 processes taking turns on 2 cores and 16 pipe messages per step, which ate most of what the
second core gave (884 against 798 env steps/s for ``DummyVecEnv``).  Here the copies are cut into
``shares`` contiguous blocks, one per core: block 0 steps in the training process itself (between
the policy's forward passes, which it would otherwise wait through), every other block in a
worker process, so a step costs one message each way per worker.

Every copy keeps its own MjData and random generator, and the reset seeds are handed out as
SB3's ``VecEnv.seed`` assigns them, so observations, rewards and episode ends are exactly those
of a ``DummyVecEnv`` over the same factories: only the wall time differs.

With ``batched=True`` (``[train] vec_env = "batch"``) each block steps its copies as one
``studio.task.batch.LineFollowBatch`` (one numpy pass per step for the block, the physics of all
its copies in one native call on the block's share of the cores: both cores for one block)
instead of one by one; the factories then build bare ``LineFollowEnv``s and ``VecMonitor`` keeps
the episode returns.  The numbers are the same (observations to the float32 cast of figures equal to
1e-12).
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import traceback
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from studio.extras import require
from studio.sim.batch import available_cores
from studio.task.batch import LineFollowBatch

# The base class is needed as the module is imported (the rule is in studio.extras).
if TYPE_CHECKING:
    from stable_baselines3.common.vec_env import VecEnv
else:
    VecEnv = require("stable_baselines3.common.vec_env").VecEnv


class _Block:
    """Copies stepped one after the other with ``DummyVecEnv``'s auto-reset semantics."""

    def __init__(self, env_fns: Sequence[Callable[[], Any]]) -> None:
        self.envs = [fn() for fn in env_fns]

    def step(
        self, actions: np.ndarray
    ) -> tuple[list[Any], list[float], list[bool], list[dict[str, Any]]]:
        observations: list[Any] = []
        rewards: list[float] = []
        dones: list[bool] = []
        infos: list[dict[str, Any]] = []
        for env, action in zip(self.envs, actions, strict=True):
            obs, reward, terminated, truncated, info = env.step(action)
            done = bool(terminated or truncated)
            info["TimeLimit.truncated"] = bool(truncated and not terminated)
            if done:
                info["terminal_observation"] = obs
                obs, info["_reset_info"] = env.reset()
            observations.append(obs)
            rewards.append(float(reward))
            dones.append(done)
            infos.append(info)
        return observations, rewards, dones, infos

    def reset(
        self, seeds: Sequence[int | None], options: Sequence[dict[str, Any]]
    ) -> tuple[list[Any], list[dict[str, Any]]]:
        pairs = [
            env.reset(seed=seed, **({"options": option} if option else {}))
            for env, seed, option in zip(self.envs, seeds, options, strict=True)
        ]
        return [p[0] for p in pairs], [p[1] for p in pairs]

    def call(self, command: str, local: Sequence[int], *args: Any) -> list[Any]:
        targets = [self.envs[i] for i in local]
        if command == "get_attr":
            return [env.get_wrapper_attr(args[0]) for env in targets]
        if command == "set_attr":
            for env in targets:
                setattr(env, args[0], args[1])
            return [None] * len(targets)
        if command == "env_method":
            name, method_args, method_kwargs = args
            return [env.get_wrapper_attr(name)(*method_args, **method_kwargs) for env in targets]
        if command == "is_wrapped":
            env_util = require("stable_baselines3.common.env_util")
            return [env_util.is_wrapped(env, args[0]) for env in targets]
        raise ValueError(f"unknown command {command!r}")

    def close(self) -> None:
        for env in self.envs:
            env.close()


class _BatchBlock(_Block):
    """Copies stepped as one :class:`studio.task.batch.LineFollowBatch`: the guards, the
    chassis, the observations and the rewards in one numpy pass per step for the block, the
    physics of all its copies in one native call on ``threads`` threads.  The factories build
    bare ``LineFollowEnv``s (no ``Monitor``: ``VecMonitor`` over the vectorised env keeps the
    episode returns)."""

    def __init__(self, env_fns: Sequence[Callable[[], Any]], threads: int = 1) -> None:
        super().__init__(env_fns)
        self.batch = LineFollowBatch(self.envs, threads=threads)
        for i, env in enumerate(self.envs):  # copies reset by their factory are live now
            if env._frame is not None:
                self.batch._load(i)

    def step(
        self, actions: np.ndarray
    ) -> tuple[list[Any], list[float], list[bool], list[dict[str, Any]]]:
        observations, rewards, terminated, truncated, infos = self.batch.step(actions)
        dones = terminated | truncated
        for info, ended, cut in zip(infos, terminated, truncated, strict=True):
            info["TimeLimit.truncated"] = bool(cut and not ended)
        rows = list(observations)
        for i in np.flatnonzero(dones):
            infos[i]["terminal_observation"] = rows[i]
            rows[i], infos[i]["_reset_info"] = self.batch.reset(int(i))
        return rows, rewards.tolist(), dones.tolist(), infos

    def reset(
        self, seeds: Sequence[int | None], options: Sequence[dict[str, Any]]
    ) -> tuple[list[Any], list[dict[str, Any]]]:
        pairs = [
            self.batch.reset(i, seed=seed, options=option or None)
            for i, (seed, option) in enumerate(zip(seeds, options, strict=True))
        ]
        return [p[0] for p in pairs], [p[1] for p in pairs]

    def call(self, command: str, local: Sequence[int], *args: Any) -> list[Any]:
        for i in local:  # the copies' own attributes, as the batch has stepped them
            self.batch.sync(i)
        result = super().call(command, local, *args)
        if command != "get_attr":  # a method or a new attribute may have changed a copy
            for i in local:
                if self.envs[i]._frame is not None:
                    self.batch._load(i)
        return result

    def close(self) -> None:
        self.batch.close()


def _worker(
    remote: Any, parent: Any, pickled_fns: bytes, batched: bool = False, threads: int = 1
) -> None:
    """A worker process's loop: one block, one message in and one out per command.  An
    exception in a copy goes back as ("error", traceback) and ends the worker."""
    parent.close()
    block: _Block | None = None
    try:
        fns = require("cloudpickle").loads(pickled_fns)
        block = _BatchBlock(fns, threads) if batched else _Block(fns)
        while True:
            command, payload = remote.recv()
            if command == "close":
                break
            result: object
            if command == "step":
                result = block.step(payload)
            elif command == "reset":
                result = block.reset(*payload)
            else:
                result = block.call(command, *payload)
            remote.send(("ok", result))
    except (EOFError, KeyboardInterrupt):
        pass
    except Exception:  # any env error goes back to the training process
        remote.send(("error", traceback.format_exc()))
    finally:
        if block is not None:
            block.close()
        remote.close()


def _receive(remote: Any) -> Any:
    """A worker's answer; RuntimeError with its traceback if a copy failed or it is gone."""
    try:
        status, result = remote.recv()
    except (EOFError, ConnectionError) as exc:
        raise RuntimeError(f"an env worker process ended unexpectedly ({exc!r})") from exc
    if status == "error":
        raise RuntimeError(f"an env worker process failed:\n{result}")
    return result


class BlockVecEnv(VecEnv):
    """``shares`` blocks of copies: block 0 in this process, the others in worker processes."""

    def __init__(
        self,
        env_fns: list[Callable[[], Any]],
        shares: int = 2,
        start_method: str = "forkserver",
        batched: bool = False,
    ) -> None:
        if shares < 1:
            raise ValueError(f"shares must be at least 1, got {shares}")
        n = len(env_fns)
        shares = min(shares, n)
        # Even blocks: the training process's policy passes and buffers cost less than a copy's
        # step (measured: 3 copies here and 5 in the worker ran 26 % slower than 4 and 4).
        bounds = [round(k * n / shares) for k in range(shares + 1)]
        self._blocks = [range(bounds[k], bounds[k + 1]) for k in range(shares)]
        # A batched block's physics threads: its share of the cores (one block: all of them).
        threads = max(1, available_cores() // shares)
        local = [env_fns[i] for i in self._blocks[0]]
        self._local = _BatchBlock(local, threads) if batched else _Block(local)
        context = mp.get_context(start_method)
        self._remotes, self._processes = [], []
        for block in self._blocks[1:]:
            remote, child = context.Pipe()
            fns = require("cloudpickle").dumps([env_fns[i] for i in block])
            # typeshed's get_context(str) is a BaseContext, which lacks the Process every
            # real context (fork, forkserver, spawn) has.
            process = context.Process(  # type: ignore[attr-defined]
                target=_worker, args=(child, remote, fns, batched, threads), daemon=True
            )
            process.start()
            child.close()
            self._remotes.append(remote)
            self._processes.append(process)
        env = self._local.envs[0]
        super().__init__(n, env.observation_space, env.action_space)
        self._actions: np.ndarray | None = None
        self._closed = False

    # --- stepping ------------------------------------------------------------------------

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)
        for remote, block in zip(self._remotes, self._blocks[1:], strict=True):
            remote.send(("step", self._actions[block.start : block.stop]))

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        assert self._actions is not None, "step_async first"
        local = self._local.step(self._actions[self._blocks[0].start : self._blocks[0].stop])
        parts = [local] + [_receive(remote) for remote in self._remotes]
        observations = [o for part in parts for o in part[0]]
        rewards = [r for part in parts for r in part[1]]
        dones = [d for part in parts for d in part[2]]
        infos = [i for part in parts for i in part[3]]
        for index, info in enumerate(infos):
            if "_reset_info" in info:
                self.reset_infos[index] = info.pop("_reset_info")
        return (
            np.stack(observations),
            np.asarray(rewards, dtype=np.float32),
            np.asarray(dones, dtype=bool),
            infos,
        )

    def reset(self) -> np.ndarray:
        seeds, options = self._seeds, self._options
        for remote, block in zip(self._remotes, self._blocks[1:], strict=True):
            remote.send(("reset", ([seeds[i] for i in block], [options[i] for i in block])))
        first = self._blocks[0]
        parts = [self._local.reset([seeds[i] for i in first], [options[i] for i in first])]
        parts += [_receive(remote) for remote in self._remotes]
        observations = [o for part in parts for o in part[0]]
        self.reset_infos = [i for part in parts for i in part[1]]
        self._reset_seeds()
        self._reset_options()
        return np.stack(observations)

    # --- the rest of SB3's VecEnv interface ------------------------------------------------

    def _call(self, command: str, indices: Any, *args: Any) -> list[Any]:
        wanted = self._get_indices(indices)
        results: dict[int, Any] = {}
        for share, block in enumerate(self._blocks):
            local = [i - block.start for i in wanted if i in block]
            if not local:
                continue
            if share == 0:
                values = self._local.call(command, local, *args)
            else:
                remote = self._remotes[share - 1]
                remote.send((command, (local, *args)))
                values = _receive(remote)
            results.update({block.start + j: v for j, v in zip(local, values, strict=True)})
        return [results[i] for i in wanted]

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return self._call("get_attr", indices, attr_name)

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        self._call("set_attr", indices, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any
    ) -> list[Any]:
        return self._call("env_method", indices, method_name, method_args, method_kwargs)

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return self._call("is_wrapped", indices, wrapper_class)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        for remote in self._remotes:
            with contextlib.suppress(BrokenPipeError, ConnectionError):  # gone already
                remote.send(("close", None))
        for process in self._processes:
            process.join(timeout=10)
        self._local.close()
