"""A torch controller as users write one (module:callable), for the worker-process tests.

A [400, 300] MLP like an SB3 DDPG/TD3 actor, with fixed weights; it imports torch at module
import, so it is exactly the case that used to hang when workers were forked after the parent
had started torch's thread pools."""

import numpy as np
import torch


class TorchActor:
    observation_dim = 8
    action_dim = 2

    def __init__(self) -> None:
        gen = torch.Generator().manual_seed(0)
        sizes = [8, 400, 300, 2]
        self.layers = [(torch.randn(o, i, generator=gen) * (1.0 / i) ** 0.5, torch.zeros(o))
                       for i, o in zip(sizes[:-1], sizes[1:])]

    def act(self, observations, generators=None):
        with torch.no_grad():
            x = torch.as_tensor(np.asarray(observations), dtype=torch.float32)
            for k, (w, b) in enumerate(self.layers):
                x = x @ w.T + b
                x = torch.relu(x) if k < len(self.layers) - 1 else torch.tanh(x)
        if __import__("os").environ.get("CLEARANCE_TEST_THREADS"):  # its thread count, to the test
            print(f"torch threads {torch.get_num_threads()}", file=__import__("sys").stderr)
        return x.numpy().astype(np.float64)
