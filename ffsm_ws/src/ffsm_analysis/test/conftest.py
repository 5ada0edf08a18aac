"""Test isolation: the in-process ROS graph of the tests gets its own DDS domain."""

import os
import random

# A leftover node of a demo or another checkout on the same machine must not answer the tests'
# service calls: pick a domain (1..101 keeps DDS ports out of the ephemeral range) unless the
# caller fixed one for the test run.
os.environ.setdefault('FFSM_TEST_DOMAIN_ID', str(random.randint(20, 101)))
os.environ['ROS_DOMAIN_ID'] = os.environ['FFSM_TEST_DOMAIN_ID']
