"""The README's Python example runs as written (docs stay true to the code)."""

import re

from conftest import ROOT


def test_readme_python_example_runs(tmp_path, monkeypatch):
    text = (ROOT / "README.md").read_text()
    block = re.search(r"## The same in Python\n```python\n(.*?)```", text, re.S).group(1)
    monkeypatch.chdir(tmp_path)
    scope: dict = {}
    exec(compile(block, "README.md", "exec"), scope)
    m = scope["motion"]
    assert m.ok and (tmp_path / "out" / "motion.json").exists()


def test_expert_escape_hatch_solves_a_transcription():
    import spacetime as st
    from spacetime.transcription import transcribe

    p = st.Problem(st.Particle(), duration=1.0, samples=21)
    p.add(st.Position((0, 0)).at_start(), st.Position((1, 0)).at_end())
    p.minimize(st.Effort())
    tr = transcribe(p)
    tr.add_constraint("apex", tr.Q[1, 10], lb=0.3, ub=0.3, time=0.5)  # raw CasADi on the unknowns
    m = st.solve(tr)
    assert m.ok and abs(m.q[10, 1] - 0.3) < 1e-8
