//! # ankle-msgs: the wire types shared by `ankled`, the simulator and Python
