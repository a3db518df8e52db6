"""perception"""

#: The perception methods: the product's default first, then the dissertation's (5.1)-(5.26).
METHODS = ("posterior", "paper")
