"""ROS 2 names a user gives as parameters, checked before anything starts (pure).

A controller name becomes part of a topic, ``/<controller>/commands``; rcl refuses a
topic name that is not made of tokens of letters, digits and underscores (not starting
with a digit) joined by single slashes, and a node would die at start-up with a
traceback. :func:`controller_name` refuses it first, in one line, naming what is allowed.
``{leg}`` stands for the leg (right or left) and is checked substituted.
"""

import re

_TOKEN = r'[A-Za-z_][A-Za-z0-9_]*'
_NAME = re.compile(r'/?%s(/%s)*\Z' % (_TOKEN, _TOKEN))


def check_controller_name(value):
    """``value`` unchanged when ``/<value>/commands`` (``{leg}`` as ``left``) is a valid
    ROS 2 topic name, else ValueError saying why (a ``param(convert=...)`` hook)."""
    if not isinstance(value, str):
        return value                # the schema's type check answers for it
    name = value.replace('{leg}', 'left')
    if not _NAME.match(name):
        raise ValueError(
            'effort_controller = %r is not a valid ROS 2 controller name (it names the '
            'topic /%s/commands); allowed: letters, digits and underscores, not '
            'starting with a digit, namespaces joined by single slashes, {leg} for the leg'
            % (value, value))
    return value
