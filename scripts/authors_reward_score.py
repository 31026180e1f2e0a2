#!/usr/bin/env python3
"""Scores policies' steps with one of the WGAIL authors' shipped T-REX reward nets.

The nets are `mujoco/reward_model/*_reward_stage{1,2}.pth` in github.com/yunke-wang/WGAIL: a
256-256 ReLU net of the raw state and action (fc1, fc2, fc3), saved by torch.save in its legacy
format. This reads that format in pure Python (no torch, no numpy) and prints each policy's mean
reward per step over the JSON lines that `learned_reward_check --steps-out` writes.

    python3 scripts/authors_reward_score.py halfcheetah_reward_stage1.pth steps.jsonl [EVERY]

EVERY (10 by default) scores every EVERY-th step: a pure-Python net is slow.
"""
import array
import collections
import json
import pickle
import struct
import sys


class _Storage:
    def __init__(self, dtype):
        self.dtype, self.data = dtype, None


class _StorageType:
    def __init__(self, name):
        self.name = name


class _Tensor:
    def __init__(self, storage, offset, size, stride):
        self.storage, self.offset, self.size, self.stride = storage, offset, size, stride

    def values(self):
        d, o = self.storage.data, self.offset
        if len(self.size) == 1:
            return [d[o + i * self.stride[0]] for i in range(self.size[0])]
        return [[d[o + i * self.stride[0] + j * self.stride[1]] for j in range(self.size[1])]
                for i in range(self.size[0])]


def load_state_dict(path):
    """A legacy-format torch.save of a state dict: three pickles, the dict, then raw storages."""
    storages = {}

    class Unpickler(pickle.Unpickler):
        def find_class(self, module, name):
            if name == '_rebuild_tensor_v2':
                return lambda storage, offset, size, stride, *_: _Tensor(storage, offset, size, stride)
            if name.endswith('Storage'):
                return _StorageType(name)
            if name == 'OrderedDict':
                return collections.OrderedDict
            return super().find_class(module, name)

        def persistent_load(self, pid):
            _, storage_type, key = pid[:3]
            return storages.setdefault(key, _Storage(storage_type.name))

    with open(path, 'rb') as f:
        for _ in range(3):  # magic number, protocol version, system info
            pickle.load(f)
        state = Unpickler(f).load()
        for key in pickle.load(f):
            storage = storages[key]
            count = struct.unpack('<q', f.read(8))[0]
            values = array.array({'FloatStorage': 'f', 'DoubleStorage': 'd'}[storage.dtype])
            values.frombytes(f.read(count * values.itemsize))
            storage.data = values
    return state


def reward_net(state):
    layers = [(state[f'fc{k}.weight'].values(), state[f'fc{k}.bias'].values()) for k in (1, 2, 3)]

    def reward(x):
        for i, (weights, biases) in enumerate(layers):
            x = [sum(w * v for w, v in zip(row, x)) + b for row, b in zip(weights, biases)]
            if i < 2:
                x = [max(0.0, v) for v in x]
        return x[0]
    return reward


def main():
    if len(sys.argv) not in (3, 4):
        sys.exit(__doc__)
    try:
        reward = reward_net(load_state_dict(sys.argv[1]))
    except (OSError, pickle.UnpicklingError, KeyError, EOFError, struct.error) as e:
        sys.exit(f'authors_reward_score: {sys.argv[1]} is not a readable legacy torch.save of a '
                 f'fc1/fc2/fc3 reward net: {e!r}')
    every = int(sys.argv[3]) if len(sys.argv) == 4 else 10
    sums, counts = collections.defaultdict(float), collections.Counter()
    try:
        lines = open(sys.argv[2])
    except OSError as e:
        sys.exit(f'authors_reward_score: cannot read the steps file {sys.argv[2]}: {e!r}')
    with lines:
        for i, line in enumerate(lines):
            if i % every == 0:
                try:
                    step = json.loads(line)
                    sums[step['policy']] += reward(step['observation'] + step['action'])
                except (ValueError, KeyError, TypeError) as e:
                    sys.exit(f'authors_reward_score: {sys.argv[2]} line {i + 1} is not a step '
                             f'(policy, observation, action): {e!r}')
                counts[step['policy']] += 1
    print('| policy | steps scored | the authors\' reward per step |\n|---|---:|---:|')
    for policy in sums:
        print(f'| {policy} | {counts[policy]} | {sums[policy] / counts[policy]:.3f} |')


if __name__ == '__main__':
    main()
