"""User tools of the ``collab-uav`` command that the ``ros2`` CLI would otherwise give.

``recorder`` (bag recording), ``topic`` (list / info / echo / hz), ``replay`` (bag playback) and
``format`` (message → YAML text shared by echo). The modules are imported only when used, so this
package stays cheap to import.
"""
