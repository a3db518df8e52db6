# Perception level output, one entry per sender heard recently.
std_msgs/Header header
SenderLink[] senders
