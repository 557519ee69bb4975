# The distributed profile of goanav: which machine runs the Zenoh router and which
# processes of the graph (deploy/graph.yaml), and so which endpoint every client uses.
#
#   on base:     goanav up --hosts deploy/distributed/hosts.yaml --host base    --scenario S --exit-on-done
#   on robot:    goanav up --hosts deploy/distributed/hosts.yaml --host robot   --scenario S --exit-on-done
#   on planner:  goanav up --hosts deploy/distributed/hosts.yaml --host planner --scenario S --exit-on-done
#   (--dry-run prints the command lines instead, e.g. to start them with `goanav run`)
#
# The router listens on its host's address, tcp/<hosts.<router.host>.address>:<router.port>
# (here tcp/10.231.0.1:7447), and every client (services, the launchers' monitors)
# connects there, waiting up to connect_timeout_ms with retry: start the hosts in any order.
# The router's address is a setting: change the router host's `address`, or set
# router.endpoint, or pass --router tcp/ADDR:PORT to `goanav up` (and `goanav run`).
# Only TCP port router.port on the router host must be reachable from the others
# (clients connect out; multicast scouting and gossip are off: no UDP 7446).
#
# The 10.231.0.0/24 addresses are an example (tests/deploy/test_netns.py builds exactly
# these hosts in network namespaces); put your machines' addresses here.
# Plain TCP, no authentication: use it on a network you trust (docs/distributed.md).
graph: ../graph.yaml          # relative to this file
router:
  host: base                  # the machine of the world: the router sits with it
  port: 7447
connect_timeout_ms: 60000     # each client waits this long for the router, ms (-1: forever)
hosts:
  base:                       # host A: router + world simulation
    address: 10.231.0.1
    services: [world]
  robot:                      # host B: sensing and tracking (the robot's computer)
    address: 10.231.0.2
    services: [sensing, tracking]
  planner:                    # host C: the planner (an off-board computer)
    address: 10.231.0.3
    services: [planner]
