# Messages of a recorded experiment, several in one delivery: what `scripts/rospo play` sends the
# bridge on /rospo/replay instead of one message per bag topic (interfaces.md section 1), each
# as its CDR bytes from the bag, unchanged, in the bag's order. A delivery costs about 0.1 ms of
# CPU on two cores, and a bag of 4 robots at 500 Hz has 5 500 messages a second; batched, the
# bridge takes one per sample. A bag topic is still published on its own while something
# subscribes to it.
string[] topics       # the bag topic of each message
uint32[] ends         # message k is data[ends[k-1]:ends[k]] (from 0 for k = 0)
uint8[] data          # the messages' CDR, encapsulation header included
