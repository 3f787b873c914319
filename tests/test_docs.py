"""docs/ stays in step with the code: the configuration reference is generated
from the schema, and every document the README links to exists."""

import re
from pathlib import Path

from jaxplan import docgen
from jaxplan.scenario import Scenario, key_info

ROOT = Path(__file__).resolve().parents[1]


def test_configuration_reference_is_not_stale():
    text = (ROOT / "docs" / "configuration.md").read_text()
    assert text == docgen.config_reference(), "docs/configuration.md is stale: run python -m jaxplan.docgen"
    for key in key_info(Scenario()):  # every key is documented
        assert f"`{key}`" in text, key


def test_readme_and_docs_links_resolve():
    for doc in [ROOT / "README.md", *(ROOT / "docs").glob("*.md")]:
        for target in re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", doc.read_text()):
            if target.startswith(("http://", "https://")):
                continue
            assert (doc.parent / target).exists(), f"{doc.name} links to missing {target}"


def _quoted():
    for doc in sorted((ROOT / "docs").glob("*.md")):
        for cmd, err, block in docgen.quoted_outputs(doc.read_text()):
            yield doc, cmd, err, block


def test_quoted_outputs_are_todays():
    """Every quoted command output in docs/ is what the command prints now
    (the sweep's, which needs a compilation, is checked by the slow main-job
    test in test_cli.py)."""
    quoted = list(_quoted())
    assert {q[1] for q in quoted} >= {"jaxplan sweep campaigns/smoke.yaml"}
    for doc, cmd, err, block in quoted:
        if cmd.startswith("jaxplan sweep"):
            continue
        assert block.strip(), f"{doc.name}: empty block for {cmd}: run python -m jaxplan.docgen --outputs"
        assert docgen.run_quoted(cmd, err, ROOT) == block, (
            f"{doc.name}: '{cmd}' is stale: python -m jaxplan.docgen --outputs"
        )


def smoke_block() -> str:
    """The smoke campaign's output as quoted in docs/getting-started.md."""
    return next(b for _, c, _, b in _quoted() if c == "jaxplan sweep campaigns/smoke.yaml")


def test_failures_table_is_the_measured_json():
    """docs/failures.md's measured table quotes benchmarks/feasibility-*.json:
    every (seed, success [CI]) of the JSON files is a row of the table."""
    import json

    text = (ROOT / "docs" / "failures.md").read_text()
    rows = [line.split("|")[2:4] for line in text.splitlines() if line.startswith("| ") and "% [" in line]
    table = {(seed.strip(), sr.strip()) for seed, sr in rows}
    n = 0
    for f in ("feasibility-cpu2.json", "feasibility-heldout-seed1403-cpu2.json"):
        for run in json.loads((ROOT / "benchmarks" / f).read_text()):
            g = run["grid"][0]
            lo, hi = g["wilson_95"]
            want = f"{100 * g['success_rate']:.1f}% [{100 * lo:.1f}, {100 * hi:.1f}]"
            assert (str(run["seed"]), want) in table, (f, run["campaign"], want)
            n += 1
    assert n == len(table) == 10
