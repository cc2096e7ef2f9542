"""Agents: the common interface and registry, and the DQN navigation agent."""

from firenav.agents.base import KNOWLEDGE_MODES, Agent, EpisodeContext, agent_names, make_agent, register_agent

__all__ = ["KNOWLEDGE_MODES", "Agent", "EpisodeContext", "agent_names", "make_agent", "register_agent"]
