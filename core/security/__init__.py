"""Security of the bus: certificates, credentials, role-based access control and the refusal of exposed plain endpoints.

One idea per module: :mod:`.certificates` (the CA and role certificates),
:mod:`.files` (secrets written atomically, owner-only), :mod:`.policy` (zenoh
access control generated from roles), :mod:`.exposure` (which endpoints reach
beyond this host, and the refusal to open them in plain text) and
:mod:`.profiles` (what ``groundling security init`` writes). docs/security.md
is the user's side of it.
"""
