"""``collab-uav graph``: draw the live ROS graph (nodes and the topics between them) as a PNG.

Connects to the current domain, waits for discovery, reads every node's publishers and
subscriptions through rclpy's graph API and draws nodes as boxes and topics as arrows from each
publisher to each subscriber, with the topic name on the arrow. ``/rosout``, ``/parameter_events``
and ``/diagnostics`` are left out unless ``--all`` is given (every node uses them).
Example: run a mission in one terminal and ``collab-uav graph --out graph.png`` in another.
"""
from __future__ import annotations

import argparse
import sys
import time
from collections import defaultdict
from pathlib import Path

from collab_uav_tools.common import OneLineParser, parse_or_report

HIDDEN = ('/rosout', '/parameter_events', '/diagnostics')
# left-to-right columns by role, so the data flows from the vehicles to the controllers
COLUMNS = (('simulator', 'ardrone_emulator', 'ardrone_bridge', 'emulator'),
           ('state_estimator', 'target_pose', 'relative_estimator'),
           ('front_autopilot', 'rear_controller', 'safety_supervisor'),
           ('recorder', 'mission', 'teleop'))


def collect(wait_s: float, show_all: bool) -> dict[str, dict[str, set[str]]]:
    """node (namespace/name) → {'pub': topics, 'sub': topics}, from the live graph."""
    import rclpy
    rclpy.init(args=[])
    node = rclpy.create_node('_collab_uav_graph')
    try:
        deadline = time.monotonic() + wait_s
        while time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
        graph: dict[str, dict[str, set[str]]] = {}
        for name, ns in node.get_node_names_and_namespaces():
            if name.startswith('_'):
                continue
            full = (ns.rstrip('/') + '/' + name)
            pubs = {t for t, _ in node.get_publisher_names_and_types_by_node(name, ns)}
            subs = {t for t, _ in node.get_subscriber_names_and_types_by_node(name, ns)}
            if not show_all:
                pubs -= set(HIDDEN)
                subs -= set(HIDDEN)
            graph[full] = {'pub': pubs, 'sub': subs}
        return graph
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


SINKS = ('recorder', 'mission_progress')  # subscribe to everything: drawn without arrows


def draw(graph: dict[str, dict[str, set[str]]], path: str) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    columns: dict[int, list[str]] = defaultdict(list)
    for node in sorted(graph):
        col = next((i for i, names in enumerate(COLUMNS) if any(n in node for n in names)), 1)
        columns[col].append(node)
    pos = {}
    height = max(len(v) for v in columns.values()) if columns else 1
    for col, nodes in columns.items():
        for row, node in enumerate(nodes):
            pos[node] = (col * 4.0, (height - 1) / 2.0 * 2.6 - row * 2.6)
    fig, ax = plt.subplots(figsize=(16, max(7, 2.6 * height)))
    edges = defaultdict(list)
    for pub_node, io in graph.items():
        for topic in io['pub']:
            for sub_node, io2 in graph.items():
                if any(k in sub_node for k in SINKS):
                    continue
                if sub_node != pub_node and topic in io2['sub']:
                    edges[(pub_node, sub_node)].append(topic)
    for (a, b), topics in edges.items():
        (x0, y0), (x1, y1) = pos[a], pos[b]
        backwards = x1 < x0  # feedback (commands back to the vehicles): arcs, in red
        colour = 'tab:red' if backwards else 'tab:blue'
        ax.annotate('', xy=(x1, y1), xytext=(x0, y0),
                    arrowprops=dict(arrowstyle='-|>', color=colour, lw=1.0, alpha=0.55,
                                    shrinkA=38, shrinkB=38,
                                    connectionstyle=f'arc3,rad={0.3 if backwards else 0.08}'))
    for node, (x, y) in pos.items():
        pubs = sorted(graph[node]['pub'])
        if 'recorder' in node:
            body = '(records every topic)'
        else:
            body = '\n'.join(pubs[:9]) + (f'\n… +{len(pubs) - 9}' if len(pubs) > 9 else '')
        ax.text(x, y, f'{node}\n' + ('─' * 12) + '\n' + body, ha='center', va='center',
                fontsize=6.5, family='monospace',
                bbox=dict(boxstyle='round,pad=0.4', fc='#f3efe0', ec='k'))
    ax.text(0.01, 0.01, 'box: node and the topics it publishes; blue arrow: data towards the '
            'controllers; red: commands back to the vehicles', transform=ax.transAxes,
            fontsize=8)
    ax.set_axis_off()
    ax.set_xlim(-2, 4.0 * max(columns) + 2 if columns else 2)
    ax.set_ylim(-height * 1.4 - 0.5, height * 1.4 + 0.5)
    ax.set_title('collab_uav node graph (live): boxes are nodes, arrows are topics', fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(argv: list[str]) -> int:
    parser = OneLineParser(prog='collab-uav graph', description=__doc__,
                           formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--out', default='runs/node_graph.png',
                        help='PNG to write (default runs/node_graph.png; runs/ is git-ignored)')
    parser.add_argument('--wait', type=float, default=3.0, metavar='S', help='discovery time')
    parser.add_argument('--all', action='store_true', help='include /rosout, /diagnostics, ...')
    args, status = parse_or_report(parser, argv)
    if args is None:
        return status
    graph = collect(args.wait, args.all)
    if not graph:
        print('collab-uav graph: error: no nodes found on this ROS domain', file=sys.stderr)
        return 1
    try:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        print(f'collab-uav graph: error: cannot create the folder of {args.out}: {err}',
              file=sys.stderr)
        return 2
    draw(graph, args.out)
    print(f'wrote {args.out}: {len(graph)} nodes')
    return 0
