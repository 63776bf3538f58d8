"""The Python examples of README.md, the user guide (docs/guide.md) and docs/learning.md run as
written (against the built FMUs)."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES_AT_LEAST = {"README.md": 3, "docs/guide.md": 3, "docs/learning.md": 1}
DOCUMENTS = tuple(EXAMPLES_AT_LEAST)
BLOCKS = [(doc, i, code) for doc in DOCUMENTS
          for i, code in enumerate(re.findall(r"```python\n(.*?)```", (ROOT / doc).read_text(), flags=re.S))]


@pytest.mark.parametrize("doc", DOCUMENTS)
def test_the_document_has_python_examples(doc):
    assert sum(d == doc for d, _, _ in BLOCKS) >= EXAMPLES_AT_LEAST[doc]


@pytest.mark.parametrize(("doc", "index", "code"), BLOCKS, ids=[f"{d}-{i}" for d, i, _ in BLOCKS])
def test_example_runs(doc, index, code, tmp_path):
    # Run in a scratch folder (examples write files), with dist/ paths made absolute.
    code = code.replace('"dist/', f'"{ROOT}/dist/')
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, f"{doc} example {index} failed:\n{code}\n{done.stderr}"
