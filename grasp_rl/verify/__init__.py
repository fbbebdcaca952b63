"""Physical verification of a grasp set: the lift and six-direction hold tests
(`verifier`) on the object a grasp file describes (`rebuild`)."""
