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
