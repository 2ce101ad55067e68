"""Per-sample time of the batch calls against a Python loop of single calls.

    python crates/python/examples/bench_learners.py [N]

A seeded stream of N (default 10 000) samples of a 2-D -> 1-D map; each
learner learns it once by update_batch and once by a loop of update (two
fresh models), then predicts it by predict_batch and by a loop of predict.
Prints microseconds per sample, the best of 3 runs.
"""

import sys
import time

import numpy as np

import autoreach


def best_of(runs, f):
    times = []
    for _ in range(runs):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return min(times)


def main():
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 10_000
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (n, 2))
    Y = (np.sin(3 * X[:, 0]) * X[:, 1])[:, None]
    for cls in (autoreach.Rfwr, autoreach.Lwpr, autoreach.Issgpr):

        def batch():
            cls(2, 1).update_batch(X, Y)

        def loop():
            m = cls(2, 1)
            for x, y in zip(X, Y):
                m.update(x, y)

        m = cls(2, 1)
        m.update_batch(X, Y)

        def predict_loop():
            for x in X:
                m.predict(x)

        us = {
            "update_batch": best_of(3, batch),
            "update loop": best_of(3, loop),
            "predict_batch": best_of(3, lambda: m.predict_batch(X)),
            "predict loop": best_of(3, predict_loop),
        }
        cells = ", ".join(f"{k} {v / n * 1e6:.2f} us" for k, v in us.items())
        print(f"{cls.__name__} ({m.n_receptive_fields} fields, {n} samples): {cells}")


if __name__ == "__main__":
    main()
