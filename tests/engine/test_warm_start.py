"""The compiled loop's disk cache keyed on the diagram's declaration: a warm start skips fusion and C
generation, and any change of a block's code or declaration changes the key (never a stale kernel)."""

import os
import subprocess
import sys
import textwrap

import numpy as np

import blocks
from blocks import library as L
from blocks.compiled.declaration import declaration_key

MODULE = '''
import blocks

class Decay(blocks.Block):
    def __init__(self, a=1.0, *, name="decay"):
        super().__init__(name)
        self.declare_state((), initial=1.0)
        self.declare_parameter("a", a)
        self.declare_output("y", (), self.calc_y, feedthrough=())

    def calc_y(self, ctx):
        return ctx.x

    def derivatives(self, ctx):
        return -RATE * ctx.p["a"] * ctx.x

RATE = {rate}

def build():
    b = blocks.DiagramBuilder()
    b.add(Decay(a=0.5))
    return b.build()
'''

RUN = textwrap.dedent('''
    import sys, json
    import blocks, blocks.symbolic.fusion as F
    import mymodel
    if sys.argv[1] == "warm":   # a warm start must not fuse the diagram
        def refuse(*a, **k):
            raise AssertionError("fused on a warm start")
        F._fuse = refuse
    res = blocks.simulate(mymodel.build(), 1.0, dt=1e-3, fused=True)
    print(json.dumps({"y": float(res["decay.y"][-1]), "cached": res.stats["cached"],
                      "scipy": any(m == "scipy" or m.startswith("scipy.") for m in sys.modules)}))
''')


def run(tmp_path, mode):
    # no bytecode of mymodel: rewritten within the same second at the same size, Python's own .pyc check
    # (mtime and size) would import the old code, which is not what this test is about
    env = dict(os.environ, BFNN_CACHE=str(tmp_path / "cache"), PYTHONPATH=str(tmp_path), PYTHONDONTWRITEBYTECODE="1")
    out = subprocess.run([sys.executable, "-c", RUN, mode], capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    import json
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_a_warm_start_skips_fusion_and_a_code_change_is_never_served_stale(tmp_path):
    (tmp_path / "mymodel.py").write_text(MODULE.format(rate=1.0))
    cold = run(tmp_path, "cold")
    warm = run(tmp_path, "warm")
    # nothing a warm start does needs scipy (importing it cost half the warm start's 0.3 s)
    assert warm == {"y": cold["y"], "cached": True, "scipy": False}
    rk4 = (1 - 0.5e-3 + 0.5**2 * 1e-6 / 2 - 0.5**3 * 1e-9 / 6 + 0.5**4 * 1e-12 / 24) ** 1000
    assert abs(cold["y"] - rk4) < 1e-12 and abs(cold["y"] - np.exp(-0.5)) < 1e-12
    # the same declaration, other code: the key changes, so the new code is fused and compiled
    (tmp_path / "mymodel.py").write_text(MODULE.format(rate=2.0))
    changed = run(tmp_path, "cold")
    assert abs(changed["y"] - np.exp(-1.0)) < 1e-11
    assert run(tmp_path, "warm")["y"] == changed["y"]


def loop(a=2.0, shape=None, name="k"):
    b = blocks.DiagramBuilder()
    b.add(L.Integrator(shape=shape, x0=1.0, name="i"))
    b.add(L.Gain(-a if shape is None else -a * np.eye(shape), name=name))
    b.connect("i.y", f"{name}.u")
    b.connect(f"{name}.y", "i.u")
    return b.build()


def test_the_key_follows_the_declaration():
    base = declaration_key(loop(), "rk4")
    assert base is not None and declaration_key(loop(), "rk4") == base          # stable
    assert declaration_key(loop(), "euler") != base                            # solver settings
    assert declaration_key(loop(shape=2), "rk4") != base                        # shapes
    assert declaration_key(loop(name="g"), "rk4") != base                       # names and wiring
    b = blocks.DiagramBuilder()
    b.add(L.Integrator(x0=1.0, name="i"))
    b.add(L.Function(lambda u, xp: -u, input_shapes=[()], name="k"))
    b.connect("i.y", "k.u")
    b.connect("k.y", "i.u")
    assert declaration_key(b.build(), "rk4") is None        # a lambda has no source to key on: slow path


def test_the_key_is_the_same_in_a_fresh_process():
    here = os.path.dirname(__file__)
    code = textwrap.dedent(f"""
        import sys; sys.path.insert(0, {here!r})
        import numpy as np, blocks
        from blocks import library as L
        from blocks.compiled.declaration import declaration_key
        from test_warm_start import loop
        print(declaration_key(loop(), "rk4"))
    """)
    for seed in ("1", "3"):  # string hashes, hence set orders, differ between these two seeds
        env = dict(os.environ, PYTHONHASHSEED=seed)
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=env)
        assert out.returncode == 0, out.stderr[-2000:]
        assert out.stdout.strip() == declaration_key(loop(), "rk4")


def test_the_compile_is_a_one_way_pipeline_and_each_stage_gives_the_library_of_the_whole(tmp_path, monkeypatch):
    """declaration key -> fused system -> step parts -> C source -> loaded library: the stages run one
    after another on the previous one's output (the kernel they give runs as batch_kernel's), and the
    compiled paths read nothing of the fused system after stage 2 (no import of fusion but fuse)."""
    import ast
    import pathlib

    from blocks.compiled import kernel as K
    monkeypatch.setenv("BFNN_CACHE", str(tmp_path / "cache"))
    b = blocks.DiagramBuilder()
    b.add(L.Integrator(x0=1.0, name="i"))
    b.add(L.Gain(-0.5, name="k"))
    b.connect("i.y", "k.u")
    b.connect("k.y", "i.u")
    d = b.build()
    chosen = blocks.sim.recorder.resolve_signals(d, None)
    fs = K.fused_system(d)
    parts = K.step_parts(fs, "rk4", chosen)
    src = K.c_source(parts, None)
    assert isinstance(parts, K.StepParts) and isinstance(src, K.CSource) and src.layout is parts.layout
    staged = K.load_library(src)
    whole = K.batch_kernel(d, "rk4", simd=False)
    assert staged.library == whole.library and staged.signals == whole.signals  # same source, same library
    ref = blocks.simulate(d, 1.0, dt=1e-3, fused=True)
    assert abs(ref["i.y"][-1] - np.exp(-0.5)) < 1e-10
    root = pathlib.Path(K.__file__).parent
    for f in root.glob("*.py"):
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.endswith("fusion"):
                assert f.name == "kernel.py" and [a.name for a in node.names] == ["fuse"], (f.name, node.module)
