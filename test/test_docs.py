"""The generated pages of docs/ are what tools/generate_docs.py writes: else run make docs."""

import importlib.util
import subprocess
import sys

from helpers import REPO
from omp_control.parameters import ALL, ALL_PATH_KEYS
from omp_control.parameters_doc import reference_markdown
from omp_control.registry import BUILT_IN, own_parameters

SCRIPT = REPO / 'tools' / 'generate_docs.py'


def load_script():
    spec = importlib.util.spec_from_file_location('generate_docs', SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_generated_pages_are_up_to_date():
    done = subprocess.run([sys.executable, str(SCRIPT), '--check'], capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr  # stale: run make docs


def test_a_stale_page_is_named_with_the_command_that_writes_it(tmp_path, monkeypatch, capsys):
    script = load_script()
    page = tmp_path / 'parameters.md'
    monkeypatch.setattr(script, 'REPO', tmp_path)
    monkeypatch.setattr(script, 'GENERATED', [(page, reference_markdown)])
    assert script.main(['--check']) == 1  # missing
    assert capsys.readouterr().err == 'parameters.md is stale: run make docs\n'
    assert script.main([]) == 0 and script.main(['--check']) == 0
    assert capsys.readouterr().out == 'wrote parameters.md\n'
    written = page.stat().st_mtime_ns
    assert script.main([]) == 0 and page.stat().st_mtime_ns == written  # not written again
    assert capsys.readouterr().out == 'parameters.md: up to date\n'
    page.write_text(page.read_text(encoding='utf-8').replace('4.5', '4.6'), encoding='utf-8')
    assert script.main(['--check']) == 1


def test_the_parameters_page_has_every_parameter_with_its_default():
    text = reference_markdown()
    specs = [*ALL, *ALL_PATH_KEYS.values(), *(s for law in BUILT_IN for s in own_parameters(law))]
    for spec in specs:
        assert f'### `{spec.name}`' in text, spec.name
    entry = text[text.index('### `master.plan_blend`'):]
    entry = entry[:entry.index('\n### ')]
    assert '* Default: `2`' in entry and '* Range: in [0, 3600] s' in entry
    assert '* Read by: `backstepping_master`, `omp-sim`' in entry
    assert '* Formerly: `controller.mppi_samples`' in text
