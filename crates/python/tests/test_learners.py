"""The learners from Python: the same numbers and files as Rust, errors that
name what was wrong and leave the model alone, batch calls that let other
Python threads run."""

import json
import math
import pickle
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import autoreach
from autoreach import Issgpr, LearnError, Lwpr, Rfwr

ROOT = Path(__file__).resolve().parents[3]
CLASSES = [Rfwr, Lwpr, Issgpr]
# Wide enough for the data below: receptive fields of metric 4 (RFWR, LWPR)
# and the kernel of their width, l = 1 / sqrt(4) (ISSGPR).
WIDE = {Rfwr: {"init_d": 4.0}, Lwpr: {"init_d": 4.0}, Issgpr: {"length_scale": 0.5}}
N_IN, N_OUT = 2, 2


def target(X):
    """A smooth 2-D -> 2-D map (a stand-in for a robot's forward map)."""
    return np.column_stack([np.sin(2 * X[:, 0]) * X[:, 1], X[:, 0] ** 2 - 0.5 * X[:, 1]])


def stream(n, seed):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-1.0, 1.0, (n, N_IN))
    return X, target(X)


GRID = np.array([[a, b] for a in np.linspace(-1, 1, 9) for b in np.linspace(-1, 1, 9)])
# outside the data: no receptive field is active there (the null output)
FAR = np.array([40.0, -40.0])


def trained(cls, n=2000, seed=1, **params):
    m = cls(N_IN, N_OUT, **WIDE[cls], **params)
    m.update_batch(*stream(n, seed))
    return m


def same(a, b):
    """Bit-equal arrays, NaN where the other has NaN (null outputs)."""
    return np.array_equal(a, b, equal_nan=True)


# --- construction and parameters ---


@pytest.mark.parametrize("cls", CLASSES)
def test_params_are_the_rust_defaults_and_round_trip(cls, tmp_path):
    m = cls(3, 2)
    m.save(tmp_path / "m.json")
    saved = json.loads((tmp_path / "m.json").read_text())["model"]["params"]
    # the Rust model holds every field; the Python dict all but the ones the
    # method does not use (those stay at their default)
    assert {k: saved[k] for k in m.params} == m.params
    unused = set(saved) - set(m.params)
    assert unused == {Rfwr: {"init_s2", "add_threshold"}, Lwpr: {"init_p", "regress_on"}, Issgpr: set()}[cls]
    if cls is Issgpr:
        # per-input lists, ints and the largest seed come back as given
        changes = dict(length_scale=[0.3, 0.4, 0.5], n_features=50, seed=2**64 - 1, forgetting=0.999)
    else:
        changes = dict(w_gen=0.2, kernel="bi_square", metric="full", max_rfs=7)
        if cls is Rfwr:
            changes["regress_on"] = [0, 2]
    changed = dict(m.params, **changes)
    assert cls(**changed).params == changed


@pytest.mark.parametrize("cls", CLASSES)
def test_docstring_documents_every_keyword_with_its_default(cls):
    doc = cls.__doc__
    for name, value in cls(1, 1).params.items():
        if name in ("n_in", "n_out"):
            continue
        default = f"{value[0]!r} each" if isinstance(value, list) else repr(value)
        assert f"  {name} : " in doc and f"default {default}" in doc, name


@pytest.mark.parametrize(
    "cls, kwargs, exc, message",
    [
        (Rfwr, {"w_gen": 1.5}, LearnError, "w_gen must be in (0, 1), got 1.5"),
        (Lwpr, {"cutoff": 0.0}, LearnError, "cutoff must be in (0, 1), got 0"),
        (Rfwr, {"final_lambda": 0.5}, LearnError, "final_lambda must be in [init_lambda, 1], got 0.5"),
        (Rfwr, {"init_d": [1.0, 2.0, 3.0]}, LearnError, "init_d must have length 2, got 3"),
        (Lwpr, {"norm_in": [1.0, float("nan")]}, LearnError, "norm_in[1] must be in (0, inf), got NaN"),
        (Rfwr, {"kernel": "box"}, LearnError, "kernel must be one of 'gaussian', 'bi_square', got 'box'"),
        (Lwpr, {"max_rfs": 0}, LearnError, "max_rfs must be in >= 1 or none, got 0"),
        (Lwpr, {"max_rfs": -2}, LearnError, "max_rfs must be in >= 1 or none, got -2"),
        (Rfwr, {"n_in": 0}, LearnError, "n_in must be in >= 1, got 0"),
        (Rfwr, {"w_gen": "0.1"}, TypeError, "w_gen must be a float, got str"),
        (Rfwr, {"w_gen": True}, TypeError, "w_gen must be a float, got bool"),
        (Lwpr, {"update_d": 1}, TypeError, "update_d must be a bool, got int"),
        (Lwpr, {"max_rfs": 2.0}, TypeError, "max_rfs must be an int or None, got float"),
        (Lwpr, {"kernel": 1}, TypeError, "kernel must be a str, got int"),
        (Rfwr, {"n_out": 1.0}, TypeError, "n_out must be an int, got float"),
        (Rfwr, {"wgen": 0.1}, TypeError, "unexpected keyword argument 'wgen'"),
        (Rfwr, {"init_s2": 1e-3}, TypeError, "'init_s2' (it is a parameter of Lwpr only)"),
        (Lwpr, {"init_p": 1e3}, TypeError, "'init_p' (it is a parameter of Rfwr only)"),
        (Rfwr, {"regress_on": [1, 0]}, LearnError, "regress_on[1] must be an input index below n_in, above the one before it, got 0"),
        (Rfwr, {"regress_on": [-1]}, LearnError, "regress_on must hold input indices below n_in, got -1"),
        (Rfwr, {"regress_on": "01"}, TypeError, "regress_on must be a list of int or None, got str"),
        (Lwpr, {"regress_on": [0]}, TypeError, "'regress_on' (it is a parameter of Rfwr only)"),
        (Issgpr, {"noise_var": 0.0}, LearnError, "noise_var must be in (0, inf), got 0"),
        (Issgpr, {"forgetting": 1.5}, LearnError, "forgetting must be in (0, 1], got 1.5"),
        (Issgpr, {"null_variance": 0.0}, LearnError, "null_variance must be in (0, 1], got 0"),
        (Issgpr, {"n_features": 5000}, LearnError, "n_features must be in [1, 4096], got 5000"),
        (Issgpr, {"n_features": -3}, LearnError, "n_features must be in [1, 4096], got -3"),
        (Issgpr, {"length_scale": [0.1, 0.2, 0.3]}, LearnError, "length_scale must have length 2, got 3"),
        (Issgpr, {"length_scale": [0.1, -1.0]}, LearnError, "length_scale[1] must be in (0, inf), got -1"),
        (Issgpr, {"norm_out": float("inf")}, LearnError, "norm_out[0] must be in (0, inf), got inf"),
        (Issgpr, {"seed": -1}, LearnError, "seed must be in [0, 2^64), got -1"),
        (Issgpr, {"seed": 2**64}, LearnError, "seed must be in [0, 2^64), got 18446744073709551616"),
        (Issgpr, {"n_in": 0}, LearnError, "n_in must be in >= 1, got 0"),
        (Issgpr, {"signal_var": "1"}, TypeError, "signal_var must be a float, got str"),
        (Issgpr, {"n_features": 10.0}, TypeError, "n_features must be an int, got float"),
        (Issgpr, {"seed": True}, TypeError, "seed must be an int, got bool"),
        (Issgpr, {"lengthscale": 0.1}, TypeError, "unexpected keyword argument 'lengthscale'; its keywords are norm_in, norm_out, length_scale, n_features, signal_var, noise_var, forgetting, null_variance, seed"),
        (Issgpr, {"w_gen": 0.1}, TypeError, "'w_gen' (it is a parameter of Rfwr and Lwpr; Issgpr does not use it)"),
        (Issgpr, {"init_d": 4.0}, TypeError, "'init_d' (it is a parameter of Rfwr and Lwpr; Issgpr does not use it)"),
        (Issgpr, {"init_p": 1e3}, TypeError, "'init_p' (it is a parameter of Rfwr only; Issgpr does not use it)"),
        (Issgpr, {"add_threshold": 0.5}, TypeError, "'add_threshold' (it is a parameter of Lwpr only; Issgpr does not use it)"),
    ],
)
def test_bad_parameters_raise_naming_field_range_and_value(cls, kwargs, exc, message):
    args = {"n_in": 2, "n_out": 1, **kwargs}
    with pytest.raises(exc) as e:
        cls(**args)
    assert message in str(e.value)
    # LearnError is a ValueError, and no ValueError escapes as something else
    assert issubclass(LearnError, ValueError)


# --- learning and predicting ---


@pytest.mark.parametrize("cls", CLASSES)
def test_batch_learning_equals_one_by_one(cls):
    X, Y = stream(3000, 2)
    a = cls(N_IN, N_OUT, **WIDE[cls])
    b = cls(N_IN, N_OUT, **WIDE[cls])
    online = a.update_batch(X, Y)
    for i, (x, y) in enumerate(zip(X, Y)):
        before = b.update(x, y)
        # a null pre-update prediction is a NaN row in the batch
        if before is None:
            assert np.isnan(online[i]).all()
        else:
            assert np.array_equal(online[i], before)
    # The batch runs the same Rust update on the same f64 values in the same
    # order, so the models are identical; 1e-12 is the bound asked of the
    # bindings and leaves room for nothing but rounding.
    np.testing.assert_allclose(a.predict_batch(GRID), b.predict_batch(GRID), rtol=0, atol=1e-12)
    assert a.n_receptive_fields == b.n_receptive_fields > 1
    assert a.n_updates == b.n_updates == 3000
    assert np.isnan(online[0]).all()  # an empty model has no prediction


@pytest.mark.parametrize("cls", CLASSES)
def test_it_learns_and_has_null_output_away_from_data(cls):
    m = trained(cls, n=6000)
    P = m.predict_batch(GRID)
    # 6000 samples of a smooth map on [-1, 1]^2: an nMSE below 0.05 is what
    # all three methods reach (docs/learners.md); a broken binding is far above
    nmse = np.mean((P - target(GRID)) ** 2, axis=0) / np.var(target(GRID), axis=0)
    assert (nmse < 0.05).all(), nmse
    assert m.predict(FAR) is None
    assert np.isnan(m.predict_batch(FAR[None, :])).all()
    for i, x in enumerate(GRID[::7]):
        assert np.array_equal(m.predict(x), P[7 * i])


# Issgpr is in CLASSES: its Jacobian, d phi / d x in closed form, is checked
# against central differences here like the others'.
@pytest.mark.parametrize("cls", CLASSES)
def test_jacobian_is_the_derivative_of_predict(cls):
    m = trained(cls, n=4000)
    x = np.array([0.3, -0.2])
    y, J = m.predict_with_jacobian(x)
    assert J.shape == (N_OUT, N_IN)
    assert np.array_equal(y, m.predict(x))
    assert np.array_equal(m.jacobian(x), J)
    h = 1e-6
    num = np.column_stack(
        [(m.predict(x + h * e) - m.predict(x - h * e)) / (2 * h) for e in np.eye(N_IN)]
    )
    # central differences: truncation O(h^2 |y'''|) ~ 1e-10 and rounding
    # ~ 1e-16 / h ~ 1e-10 for slopes of order 1; 1e-6 leaves a wide margin
    np.testing.assert_allclose(J, num, atol=1e-6)
    assert m.predict_with_jacobian(FAR) is None and m.jacobian(FAR) is None


def test_lwpr_confidence_and_rfwr_unsupported():
    m = trained(Lwpr)
    y, sigma = m.predict_with_confidence([0.1, 0.2])
    assert np.array_equal(y, m.predict([0.1, 0.2]))
    assert sigma.shape == (N_OUT,) and (sigma > 0).all()
    with pytest.raises(NotImplementedError, match="rfwr does not provide confidence bounds"):
        trained(Rfwr).predict_with_confidence([0.1, 0.2])


def test_issgpr_confidence_is_latent_plus_noise_and_none_away_from_data():
    norm_out = [1.0, 3.0]
    m = trained(Issgpr, norm_out=norm_out)
    x = [0.1, 0.2]
    y, sigma = m.predict_with_confidence(x)
    assert np.array_equal(y, m.predict(x))
    p = m.params
    # sigma = norm_out sqrt(latent + noise_var) with 0 <= latent <=
    # null_variance signal_var wherever there is a prediction (docs/learners.md,
    # section ISSGPR); inside 2000 samples the latent part is small, so sigma
    # is within 10% of the noise alone
    sd = sigma / np.array(norm_out)
    np.testing.assert_allclose(sd[0], sd[1], rtol=1e-12)  # one variance, scaled per output
    assert math.sqrt(p["noise_var"]) <= sd[0] <= math.sqrt(p["noise_var"] + p["null_variance"] * p["signal_var"])
    assert sd[0] < 1.1 * math.sqrt(p["noise_var"])
    assert m.predict_with_confidence(FAR) is None


def test_issgpr_seed_draws_the_frequencies():
    X, Y = stream(300, 10)
    a, b, c = Issgpr(N_IN, N_OUT, seed=7), Issgpr(N_IN, N_OUT, seed=7), Issgpr(N_IN, N_OUT, seed=8)
    for m in (a, b, c):
        m.update_batch(X, Y)
    # the same seed gives the same model, bit for bit; another seed other
    # frequencies, so other predictions (equal ones would mean it is ignored)
    assert a.to_bytes() == b.to_bytes()
    assert not same(a.predict_batch(GRID), c.predict_batch(GRID))


@pytest.mark.parametrize("cls", CLASSES)
def test_any_real_array_like_gives_the_same_numbers(cls):
    X, Y = stream(500, 3)
    ref = cls(N_IN, N_OUT)
    ref.update_batch(X, Y)
    x = X[7]
    forms = [
        list(x),
        tuple(x),
        x.astype(np.float64).copy(order="F"),
        np.repeat(X, 2, axis=1)[7, ::2],  # a strided view
    ]
    for form in forms:
        assert np.array_equal(ref.predict(form), ref.predict(x))
    ints = np.array([[0, 1], [1, 0]], dtype=np.int32)
    assert same(ref.predict_batch(ints), ref.predict_batch(ints.astype(float)))
    assert same(ref.predict_batch(np.asfortranarray(X)), ref.predict_batch(X))
    assert ref.predict_batch(np.empty((0, N_IN))).shape == (0, N_OUT)


# --- bad input: the error names the argument, the model does not change ---

GOOD_X, GOOD_Y = [0.1, 0.2], [0.3, 0.4]


def batch_with_bad_third_row(which, value):
    X, Y = stream(5, 4)
    (X if which == "X" else Y)[2, 1] = value
    return X, Y


BAD_CALLS = [
    ("update", ([0.1], GOOD_Y), LearnError, "x must be a 1-D array of length 2 (n_in), got shape (1,)"),
    ("update", ([[0.1, 0.2]], GOOD_Y), LearnError, "x must be a 1-D array of length 2 (n_in), got shape (1, 2)"),
    ("update", (0.1, GOOD_Y), LearnError, "x must be a 1-D array of length 2 (n_in), got shape ()"),
    ("update", (GOOD_X, [0.3]), LearnError, "y must be a 1-D array of length 2 (n_out), got shape (1,)"),
    ("update", ([0.1, float("nan")], GOOD_Y), LearnError, "x[1] must be finite, got NaN"),
    ("update", (GOOD_X, [float("inf"), 0.0]), LearnError, "y[0] must be finite, got inf"),
    ("update", (["a", "b"], GOOD_Y), TypeError, "x must be an array of real numbers (int or float), got dtype <U1"),
    ("update", ([1 + 2j, 0], GOOD_Y), TypeError, "got dtype complex128"),
    ("update", (None, GOOD_Y), TypeError, "x must be an array of real numbers (int or float), got dtype object"),
    ("update", (GOOD_X, [True, False]), TypeError, "y must be an array of real numbers (int or float), got dtype bool"),
    ("update", ([[0.1], [0.1, 0.2]], GOOD_Y), LearnError, "x must be an array of numbers, numpy cannot read it"),
    ("update_batch", (GOOD_X, [GOOD_Y]), LearnError, "X must be a 2-D array of shape (n, 2) (one sample per row, n_in columns), got shape (2,)"),
    ("update_batch", (np.zeros((3, 2)), np.zeros((4, 2))), LearnError, "Y must be a 2-D array of shape (3, 2) (one row per row of X, n_out columns), got shape (4, 2)"),
    ("update_batch", (np.zeros((3, 3)), np.zeros((3, 2))), LearnError, "X must be a 2-D array of shape (n, 2)"),
    ("update_batch", batch_with_bad_third_row("X", np.nan), LearnError, "X[2, 1] must be finite, got NaN"),
    ("update_batch", batch_with_bad_third_row("Y", -np.inf), LearnError, "Y[2, 1] must be finite, got -inf"),
    ("update_batch", (np.zeros((3, 2), dtype=complex), np.zeros((3, 2))), TypeError, "X must be an array of real numbers (int or float), got dtype complex128"),
    ("predict", ([0.1, 0.2, 0.3],), LearnError, "x must be a 1-D array of length 2 (n_in), got shape (3,)"),
    ("predict", ("ab",), TypeError, "got dtype <U2"),
    ("predict_batch", (np.zeros((3, 1)),), LearnError, "X must be a 2-D array of shape (n, 2) (one sample per row, n_in columns), got shape (3, 1)"),
    ("predict_batch", (np.array([[0.0, 0.0], [0.0, np.nan]]),), LearnError, "X[1, 1] must be finite, got NaN"),
    ("jacobian", ([0.1],), LearnError, "x must be a 1-D array of length 2 (n_in), got shape (1,)"),
    ("predict_with_jacobian", ([np.inf, 0.0],), LearnError, "x[0] must be finite, got inf"),
    ("predict_with_confidence", ([0.1],), LearnError, "x must be a 1-D array of length 2 (n_in), got shape (1,)"),
    ("from_bytes", (b"\x0fnot a model at all",), LearnError, "malformed postcard model"),
    ("__setstate__", (b"",), LearnError, "malformed postcard model"),
]


@pytest.mark.parametrize("cls", CLASSES)
@pytest.mark.parametrize("method, args, exc, message", BAD_CALLS, ids=[f"{c[0]}-{i}" for i, c in enumerate(BAD_CALLS)])
def test_bad_input_raises_with_its_message_and_changes_nothing(cls, method, args, exc, message):
    m = trained(cls, n=500)
    before = (m.n_updates, m.n_receptive_fields, m.predict_batch(GRID), m.to_bytes())
    with pytest.raises(exc) as e:
        getattr(m, method)(*args)
    assert message in str(e.value)
    after = (m.n_updates, m.n_receptive_fields, m.predict_batch(GRID), m.to_bytes())
    assert before[:2] == after[:2]
    assert same(before[2], after[2])
    # the saved state, every receptive field's every number, is unchanged
    assert before[3] == after[3]


@pytest.mark.parametrize("cls", CLASSES)
def test_bad_files_raise(cls, tmp_path):
    (tmp_path / "garbage.json").write_text("{ not json")
    with pytest.raises(LearnError, match="malformed json model"):
        cls.load(tmp_path / "garbage.json")
    other = Lwpr if cls is Rfwr else Rfwr
    other(2, 1).save(tmp_path / "other.bin")
    with pytest.raises(LearnError, match=f"holds a {other.__name__.lower()} model, expected {cls.__name__.lower()}"):
        cls.load(tmp_path / "other.bin")
    with pytest.raises(OSError, match="cannot read"):
        cls.load(tmp_path / "missing.bin")
    with pytest.raises(OSError, match="cannot write"):
        cls(2, 1).save(tmp_path / "no-such-dir" / "m.bin")


# --- files and pickling ---


@pytest.mark.parametrize("cls", CLASSES)
@pytest.mark.parametrize("name", ["m.json", "m.bin"])
def test_save_load_and_pickle_keep_the_whole_state(cls, name, tmp_path):
    m = trained(cls)
    m.save(tmp_path / name)
    if name.endswith(".json"):
        assert json.loads((tmp_path / name).read_text())["learner"] == cls.__name__.lower()
    else:
        assert (tmp_path / name).read_bytes() == m.to_bytes()
    copies = [cls.load(tmp_path / name), cls.load(str(tmp_path / name)), pickle.loads(pickle.dumps(m))]
    X, Y = stream(500, 9)
    m.update_batch(X, Y)
    for c in copies:
        assert type(c) is cls and c.params == m.params
        # going on learning from the copy gives the same model: nothing of
        # the learning state (forgetting factors, metric rates) was lost
        c.update_batch(X, Y)
        assert c.n_updates == m.n_updates and c.n_receptive_fields == m.n_receptive_fields
        assert same(c.predict_batch(GRID), m.predict_batch(GRID))


def test_repr_and_module():
    m = trained(Lwpr, n=100)
    assert repr(m) == f"Lwpr(n_in=2, n_out=2, n_receptive_fields={m.n_receptive_fields}, n_updates=100)"
    assert autoreach.Rfwr is autoreach._autoreach.Rfwr and Rfwr.__module__ == "autoreach"
    g = Issgpr(2, 1, n_features=30)
    # ISSGPR's size is its 2 D features, fixed from the start
    assert g.n_features == 30 and g.n_receptive_fields == 60
    assert repr(g) == "Issgpr(n_in=2, n_out=1, n_receptive_fields=60, n_updates=0)"
    assert autoreach.Issgpr is autoreach._autoreach.Issgpr and Issgpr.__module__ == "autoreach"
    assert {"Rfwr", "Lwpr", "Issgpr"} <= set(autoreach.__all__)
    assert LearnError.__module__ == "autoreach"


# --- the same numbers and files as Rust ---


def cargo_example(args):
    """Runs crates/learn/examples/learn_csv.rs, the Rust learners on a CSV."""
    if shutil.which("cargo") is None:
        pytest.skip("cargo is not on PATH: the Rust side of the comparison cannot run")
    if not (ROOT / "crates" / "learn" / "examples" / "learn_csv.rs").exists():
        pytest.skip(f"no autoreach source tree at {ROOT}")
    cmd = ["cargo", "run", "--release", "--quiet", "-p", "autoreach-learn", "--example", "learn_csv", "--", *map(str, args)]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=1800)
    assert done.returncode == 0, done.stderr
    return done.stdout


def write_csv(path, X, Y):
    # repr() of a float is the shortest text that parses back to the same
    # f64, so Rust reads exactly the numbers Python learns
    lines = ["x0,x1,y0,y1"] + [",".join(repr(float(v)) for v in row) for row in np.hstack([X, Y])]
    path.write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize("cls", CLASSES)
def test_rust_and_python_learn_alike_and_read_each_others_files(cls, tmp_path):
    name = cls.__name__.lower()
    X, Y = stream(3000, 5)
    half = 1500
    write_csv(tmp_path / "all.csv", X, Y)
    write_csv(tmp_path / "second.csv", X[half:], Y[half:])

    # Rust learns the whole stream from scratch with the reference defaults
    out = cargo_example([tmp_path / "all.csv", N_IN, name, 1, "--save", tmp_path / "rust.json"])
    py = cls(N_IN, N_OUT)
    py.update_batch(X, Y)
    rust = cls.load(tmp_path / "rust.json")
    assert f"receptive fields: {py.n_receptive_fields}" in out
    # The same code on the same f64 values in the same order: 1e-12 is the
    # bound asked of the bindings (a different optimisation of the two
    # builds could reorder nothing but rounding).
    np.testing.assert_allclose(rust.predict_batch(GRID), py.predict_batch(GRID), rtol=0, atol=1e-12)
    assert np.array_equal(np.isnan(rust.predict_batch(GRID)), np.isnan(py.predict_batch(GRID)))
    assert rust.n_receptive_fields == py.n_receptive_fields and rust.n_updates == 3000

    # Python learns the first half and saves (postcard); Rust loads it,
    # learns the second half and saves (JSON); Python loads that
    first = cls(N_IN, N_OUT)
    first.update_batch(X[:half], Y[:half])
    first.save(tmp_path / "first.bin")
    cargo_example([tmp_path / "second.csv", N_IN, name, 1, "--load", tmp_path / "first.bin", "--save", tmp_path / "both.json"])
    both = cls.load(tmp_path / "both.json")
    np.testing.assert_allclose(both.predict_batch(GRID), py.predict_batch(GRID), rtol=0, atol=1e-12)
    assert both.n_receptive_fields == py.n_receptive_fields and both.n_updates == 3000


# --- the GIL is released in batch calls ---


@pytest.mark.parametrize("method", ["update_batch", "predict_batch"])
def test_batch_calls_let_other_python_threads_run(method):
    m = Rfwr(N_IN, N_OUT, init_d=4.0)
    m.update_batch(*stream(2000, 6))
    count = [0]
    stop = threading.Event()

    def counter():
        while not stop.is_set():
            count[0] += 1

    def timed_call(X, Y):
        t = time.perf_counter()
        getattr(m, method)(*((X, Y) if method == "update_batch" else (X,)))
        return time.perf_counter() - t

    # size the batch to last about half a second, so that it is long against
    # the interpreter's switch interval (5 ms by default)
    probe = timed_call(*stream(20_000, 7))
    n = int(min(5_000_000, max(20_000, 20_000 * 0.5 / max(probe, 1e-6))))
    X, Y = stream(n, 8)
    t = threading.Thread(target=counter, daemon=True)
    t.start()
    time.sleep(0.2)  # the counter runs alone: its rate
    c0 = count[0]
    time.sleep(0.2)
    rate = (count[0] - c0) / 0.2
    start = count[0]
    duration = timed_call(X, Y)
    during = count[0] - start
    stop.set()
    t.join()
    interval = sys.getswitchinterval()
    assert duration > 20 * interval, "the batch was too short to tell"
    # Holding the GIL, the call lets the counter run only while the main
    # thread waits for the GIL just before and after it: about one or two
    # switch intervals' worth of counting (1.5 measured with a build that
    # holds it). Released, the counter runs through the call (45% of its
    # solo rate measured on a loaded 2-core machine). Ten intervals' worth
    # (50 ms of a call of about half a second) keeps a wide margin on both
    # sides: the counter may slow to a tenth of its solo speed.
    assert during > 10 * interval * rate, (during, rate, duration)


def test_the_docs_example_runs(tmp_path, monkeypatch):
    doc = ROOT / "docs" / "python.md"
    if not doc.exists():
        pytest.skip(f"no docs/python.md at {ROOT}")
    section = doc.read_text().split("## Learners", 1)[1]
    code = section.split("```python\n", 1)[1].split("```", 1)[0]
    monkeypatch.chdir(tmp_path)  # it saves model.json in the working directory
    exec(compile(code, "docs/python.md", "exec"), {})
    assert (tmp_path / "model.json").exists()
