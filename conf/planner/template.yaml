# The task's plan template is the plan.
name: template
