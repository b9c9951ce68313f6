"""Scripted reference controllers (test fixtures): they show that a shipped spec is satisfiable.

They use the model freely (kinematics, mass matrix); the product learns from transitions only.
"""
