"""Every topic and parameter has its documentation (issue 3)."""
from pathlib import Path

from emva_ros import topics
from emva_ros.nodes.docs import markdown

DOCS = Path(__file__).resolve().parents[1] / 'msg_docs'


def test_parameters_doc_is_current():
    assert (DOCS / 'parameters.md').read_text() == markdown(), \
        'run: python -m emva_ros.nodes.docs > msg_docs/parameters.md'


def test_every_topic_has_its_page_with_its_type():
    index = (DOCS / 'README.md').read_text()
    for name, msgtype in topics.TYPES.items():
        page = DOCS / (name.split('/')[-1] + '.md')
        assert page.exists(), page
        assert msgtype in page.read_text().replace('std_msgs/msg/String (JSON)',
                                                   'std_msgs/msg/String')
        assert f'`{topics.absolute(name)}`' in index
