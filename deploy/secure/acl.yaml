# Access-control policy of the goanav secure profile (read by shared.zconfig.acl_config on
# the router; `make certs` makes one certificate and password per identity listed here).
#
# identities: who may connect at all (certificate common name AND user name). Each may
#   subscribe, query, answer queries, use liveliness tokens on goanav keys, receive every
#   publication, and put on every topic that has no writers below.
# writers: topic name (shared/topics.py: cmd, scan, truth, ...) -> the only identities
#   that may put on it, for every robot. Everything else is denied (default deny).
#
# To add a real sensor: add its name to identities and to writers.scan, run `make certs`
# (existing certificates are kept) and restart the router. See README.md.
identities:
  - world
  - sensing
  - tracking
  - planner
  - ext-sensor     # an external (real) laser publishing goanav/<robot>/scan itself
  - operator       # tools: goanav status, viewers, monitors (no protected writes)
  - intruder       # TEST ONLY: valid credentials, no rights on protected topics
writers:
  cmd: [planner]
  scan: [sensing, ext-sensor]
  truth: [world]
