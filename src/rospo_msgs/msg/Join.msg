# A robot announces itself on /rospo/join (reliable, transient local): the robots it lists that
# do not list it (it is outside their graph file: added mid-run) subscribe to its exchange.
uint32 agent_id
uint32[] neighbors
