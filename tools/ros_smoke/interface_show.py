#!/usr/bin/env python3
"""Print a message definition fully expanded, like `ros2 interface show` (which the PyPI
wheels do not ship): the top-level .msg verbatim, nested types indented by a tab with
their comments and blank lines stripped. usage: interface_show.py pkg/msg/Type ...
Needs only AMENT_PREFIX_PATH (source VENV/setup.sh); opens no DDS participant."""
import os
import re
import sys

from ament_index_python.packages import get_package_share_directory

PRIMITIVES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16',
              'uint16', 'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'}


def msg_lines(pkg, name):
    path = os.path.join(get_package_share_directory(pkg), 'msg', name + '.msg')
    with open(path) as f:
        return f.read().splitlines()


def show(pkg, name, depth=0):
    for line in msg_lines(pkg, name):
        body = line.split('#', 1)[0].rstrip() if depth else line
        if depth and not body.strip():
            continue
        print('\t' * depth + body)
        fields = body.split('#', 1)[0].split()
        if len(fields) < 2 or '=' in body.split('#', 1)[0]:
            continue                           # comment, blank line or constant
        base = re.sub(r'(\[.*\]|<=\d+)$', '', fields[0])
        if base in PRIMITIVES or base.split('<=')[0] in PRIMITIVES:
            continue
        sub_pkg, sub_name = base.split('/') if '/' in base else (pkg, base)
        if base == 'Header' and '/' not in fields[0]:
            sub_pkg = 'std_msgs'
        show(sub_pkg, sub_name, depth + 1)


for arg in sys.argv[1:] or ['stretch_rig_msgs/msg/StretchCommand', 'stretch_rig_msgs/msg/RigState',
                            'stretch_rig_msgs/msg/CylinderProfile']:
    pkg, _, name = arg.split('/')
    print('=== %s' % arg)
    show(pkg, name)
    print()
