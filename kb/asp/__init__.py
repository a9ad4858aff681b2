"""One toolkit for clingo: its syntax trees and the atoms of its answers."""
